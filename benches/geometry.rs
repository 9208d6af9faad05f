//! ns per call of the geometry core. Every number is read against `baseline/quat_mul`
//! (one quaternion product) measured in the same run, since the machine is noisy.
//!
//! The `*_slice/*`, `map_batch/*` and `iom_batch/*` rows map the whole 1024-case slice per iteration and
//! declare 1024 elements, so `benches/table.py` shows them per mapping.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use iom_viz::geometry::{
    Axis, Degeneracy, FopOptions, IomCommand, MapInput, MapOutput, Method, Rot,
    batch::{fop_twist_batch, iom_batch, map_batch},
    brute::fop_brute,
    fastmath,
    fop::{fop_paper, fop_twist},
    mapping::map,
    so3,
};
use nalgebra::{Quaternion, Unit, Vector3};
use wide::f64x4;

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
    let inputs: Vec<MapInput> = cs
        .iter()
        .map(|&(r_m, r_s, kappa)| MapInput {
            r_m,
            r_s,
            kappa,
            p_m: Vector3::zeros(),
        })
        .collect();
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
    // The twist FOP needs two arctangents (θ_min and the distance), each as atan of a
    // quotient: this is its floor. atan2 is shown for comparison.
    g.bench_function("baseline/atan_div", |b| {
        b.iter(|| {
            let w = &ws[idx()];
            black_box((black_box(w.x) / black_box(w.y).abs()).atan())
        })
    });
    g.bench_function("baseline/atan2", |b| {
        b.iter(|| {
            let w = &ws[idx()];
            black_box(black_box(w.x).atan2(black_box(w.y)))
        })
    });
    // The batch path's arctangent, one call (compare baseline/atan_div).
    g.bench_function("fastmath/atan_ratio", |b| {
        b.iter(|| {
            let w = &ws[idx()];
            black_box(fastmath::atan_ratio(black_box(w.x), black_box(w.y).abs()))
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
        b.iter(|| map(Method::Iom, black_box(&inputs[idx()]), &o, None))
    });
    g.bench_function("map/iom-paper", |b| {
        b.iter(|| map(Method::IomPaper, black_box(&inputs[idx()]), &o, None))
    });
    g.bench_function("brute/720", |b| {
        b.iter(|| {
            let (r1, r2, k) = &cs[idx()];
            fop_brute(black_box(r1), black_box(r2), black_box(k), 720)
        })
    });
    // Whole slices from here on: per iteration 1024 mappings into a preallocated output.
    g.throughput(Throughput::Elements(N as u64));
    let blank = MapOutput {
        r_sd: Rot::identity(),
        p_sd: Vector3::zeros(),
        theta_min: None,
        distance: 0.0,
        degenerate_margin: None,
        status: Degeneracy::Regular,
    };
    let mut out = vec![blank; N];
    // The scalar path over the same slice, for the batch's speed-up without the index and
    // black_box overhead of the single-call rows.
    g.bench_function("map_slice/iom", |b| {
        b.iter(|| {
            for (c, slot) in black_box(&inputs).iter().zip(out.iter_mut()) {
                *slot = map(Method::Iom, c, &o, None);
            }
            black_box(&out);
        })
    });
    g.bench_function("map_batch/iom", |b| {
        b.iter(|| {
            map_batch(Method::Iom, black_box(&inputs), &o, None, &mut out).unwrap();
            black_box(&out);
        })
    });
    // The command alone (R_sd, p_sd, θ_min, status), without the distance and margin.
    let mut commands = vec![
        IomCommand {
            r_sd: Rot::identity(),
            p_sd: Vector3::zeros(),
            theta_min: 0.0,
            status: Degeneracy::Regular,
        };
        N
    ];
    g.bench_function("iom_batch/command", |b| {
        b.iter(|| {
            iom_batch(black_box(&inputs), &o, None, &mut commands).unwrap();
            black_box(&commands);
        })
    });
    // Four lanes of the arctangent over the slice, per element.
    let (ys, xs): (Vec<f64>, Vec<f64>) = ws.iter().map(|w| (w.x, w.y.abs())).unzip();
    let mut atans = vec![0.0; N];
    g.bench_function("fastmath_slice/atan_ratio_x4", |b| {
        b.iter(|| {
            let (ys, xs) = (black_box(&ys), black_box(&xs));
            for (i, a) in atans.chunks_exact_mut(4).enumerate() {
                let y = f64x4::new(ys[4 * i..4 * i + 4].try_into().unwrap());
                let x = f64x4::new(xs[4 * i..4 * i + 4].try_into().unwrap());
                a.copy_from_slice(&fastmath::atan_ratio_x4(y, x).to_array());
            }
            black_box(&atans);
        })
    });
    let prev: Vec<f64> = (0..N).map(|i| i as f64 * 1e-3).collect();
    g.bench_function("map_batch/iom_previous_theta", |b| {
        b.iter(|| {
            map_batch(Method::Iom, black_box(&inputs), &o, Some(&prev), &mut out).unwrap();
            black_box(&out);
        })
    });
    let (r_m, r_s, k): (Vec<Rot>, Vec<Rot>, Vec<Axis>) = (
        cs.iter().map(|c| c.0).collect(),
        cs.iter().map(|c| c.1).collect(),
        cs.iter().map(|c| c.2).collect(),
    );
    let mut fops: Vec<_> = (0..N)
        .map(|i| fop_twist(&r_m[i], &r_s[i], &k[i], &o, None))
        .collect();
    g.bench_function("fop_batch/twist", |b| {
        b.iter(|| {
            fop_twist_batch(black_box(&r_m), &r_s, &k, &o, None, &mut fops).unwrap();
            black_box(&fops);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
