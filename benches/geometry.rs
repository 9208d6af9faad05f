//! ns per call of the geometry core. Every number is read against `baseline/quat_mul`
//! (one quaternion product) measured in the same run, since the machine is noisy.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iom_viz::geometry::{
    Axis, FopOptions, MapInput, Method, Rot,
    brute::fop_brute,
    fop::{fop_paper, fop_twist},
    mapping::map,
    so3,
};
use nalgebra::{Quaternion, Unit, Vector3};

const N: usize = 1024;

/// Deterministic pseudo-random cases (xorshift), so every run measures the same inputs.
fn cases() -> Vec<(Rot, Rot, Axis)> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..N)
        .map(|_| {
            let a = Rot::from_quaternion(Quaternion::new(next(), next(), next(), next()));
            let b = Rot::from_quaternion(Quaternion::new(next(), next(), next(), next()));
            let k = Unit::new_normalize(Vector3::new(next(), next(), next()));
            (a, b, k)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cs = cases();
    let ws: Vec<Vector3<f64>> = cs.iter().map(|(a, _, _)| so3::log(a) * 0.999).collect();
    let o = FopOptions::default();
    let mut g = c.benchmark_group("geometry");
    let mut i = 0usize;
    let mut idx = move || {
        i = (i + 1) & (N - 1);
        i
    };
    g.bench_function("baseline/quat_mul", |b| {
        b.iter(|| {
            let (r1, r2, _) = &cs[idx()];
            black_box(black_box(r1) * black_box(r2))
        })
    });
    // The twist FOP needs two atan2 (θ_min and the distance): this is its floor.
    g.bench_function("baseline/atan2", |b| {
        b.iter(|| {
            let w = &ws[idx()];
            black_box(black_box(w.x).atan2(black_box(w.y)))
        })
    });
    g.bench_function("so3/exp", |b| b.iter(|| so3::exp(black_box(&ws[idx()]))));
    g.bench_function("so3/log", |b| b.iter(|| so3::log(black_box(&cs[idx()].0))));
    g.bench_function("fop/twist", |b| {
        b.iter(|| {
            let (r1, r2, k) = &cs[idx()];
            fop_twist(black_box(r1), black_box(r2), black_box(k), &o, None)
        })
    });
    g.bench_function("fop/paper", |b| {
        b.iter(|| {
            let (r1, r2, k) = &cs[idx()];
            fop_paper(black_box(r1), black_box(r2), black_box(k), &o, None)
        })
    });
    g.bench_function("map/iom", |b| {
        b.iter(|| {
            let (r_m, r_s, kappa) = cs[idx()];
            let inp = MapInput {
                r_m,
                r_s,
                kappa,
                p_m: Vector3::zeros(),
            };
            map(Method::Iom, black_box(&inp), &o, None)
        })
    });
    g.bench_function("map/iom-paper", |b| {
        b.iter(|| {
            let (r_m, r_s, kappa) = cs[idx()];
            let inp = MapInput {
                r_m,
                r_s,
                kappa,
                p_m: Vector3::zeros(),
            };
            map(Method::IomPaper, black_box(&inp), &o, None)
        })
    });
    g.bench_function("brute/720", |b| {
        b.iter(|| {
            let (r1, r2, k) = &cs[idx()];
            fop_brute(black_box(r1), black_box(r2), black_box(k), 720)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
