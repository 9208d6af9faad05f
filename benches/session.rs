//! The session step (mapping + controller + record) against the bare IOM mapping, in
//! the same run. Goal: ≤ 1 µs per step and lane. Both controllers: the pseudo-inverse
//! default and the hierarchical QP.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iom_viz::geometry::mapping::kappa_from_q5;
use iom_viz::geometry::{EpdmAxis, MapInput, Mapper, Method};
use iom_viz::robot::{Configuration, Controller, ControllerConfig, ControllerKind, TeleopMan};
use iom_viz::session::script::rotations;
use iom_viz::session::{Session, SessionConfig};

fn bench(c: &mut Criterion) {
    let script = rotations(Configuration::Two);
    let samples: Vec<_> = (0..1000)
        .map(|k| script.sample(k as f64 * 1e-3 + 1.0))
        .collect();
    let tm = TeleopMan::default();
    let model = iom_viz::robot::RobotModel::from(tm);
    let q = Configuration::Two.joints();
    let pose = tm.fk(&q);
    let inputs: Vec<_> = samples
        .iter()
        .map(|s| MapInput {
            r_m: s.r,
            r_s: pose.r,
            kappa: kappa_from_q5(q[4]),
            p_m: s.p,
        })
        .collect();

    let mut g = c.benchmark_group("session");
    // Baseline: the bare IOM mapping (swing-twist FOP) of one case.
    g.bench_function("iom_mapping_only", |b| {
        let mut m = Mapper::new(Method::Iom);
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % inputs.len();
            black_box(m.map(black_box(&inputs[i])))
        })
    });
    // The controller alone (FK, Jacobian, two damped pseudo-inverses or two QPs, limits).
    for kind in ControllerKind::ALL {
        let name = match kind {
            ControllerKind::PseudoInverse => "controller_step_only".to_string(),
            k => format!("controller_step_only_{}", k.name()),
        };
        g.bench_function(name.as_str(), |b| {
            let ctl = Controller::new(ControllerConfig {
                kind,
                ..ControllerConfig::default()
            });
            let mut qq = q;
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % inputs.len();
                let mut qn = qq;
                black_box(ctl.step(&model, &mut qn, &inputs[i].p_m, &inputs[i].r_m));
                qq = if i == 0 { q } else { qn };
            })
        });
    }
    // One loop for every lane set: 1 lane per method, then the three methods side by side.
    let lane_sets: [(String, Vec<Method>); 4] = [
        (
            format!("session_step_1_lane_{}", Method::Iom),
            vec![Method::Iom],
        ),
        (
            format!("session_step_1_lane_{}", Method::Dmm),
            vec![Method::Dmm],
        ),
        (
            format!("session_step_1_lane_{}", Method::Epdm(EpdmAxis::X)),
            vec![Method::Epdm(EpdmAxis::X)],
        ),
        (
            "session_step_3_lanes_dmm_epdm_iom".to_string(),
            vec![Method::Dmm, Method::Epdm(EpdmAxis::X), Method::Iom],
        ),
    ];
    let qp = SessionConfig {
        controller: ControllerConfig {
            kind: ControllerKind::HierarchicalQp,
            ..ControllerConfig::default()
        },
        ..SessionConfig::default()
    };
    let runs = lane_sets
        .iter()
        .map(|(n, m)| (n.clone(), m, SessionConfig::default()))
        .chain(std::iter::once((
            format!("session_step_1_lane_{}_hierarchical_qp", Method::Iom),
            &lane_sets[0].1,
            qp,
        )));
    for (name, methods, config) in runs {
        g.bench_function(name.as_str(), |b| {
            let mut s = Session::new(config.clone(), methods, q).unwrap();
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % samples.len();
                if i == 0 {
                    s.reset(q).unwrap();
                }
                s.step(black_box(&samples[i])).unwrap();
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
