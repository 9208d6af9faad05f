//! The paper's Section VI findings, asserted on the full scripted runs (the same runs
//! `iom-viz experiment all` writes).

use iom_viz::experiment::{self, Experiment, Run, RunSummary};
use iom_viz::geometry::{EpdmAxis, Method};
use iom_viz::robot::Configuration;

fn find<'a>(rows: &'a [(RunSummary, &'a Run)], m: Method, c: Option<u8>) -> &'a RunSummary {
    &rows
        .iter()
        .find(|(s, _)| s.method == m.name() && s.configuration == c)
        .unwrap_or_else(|| panic!("no run {m} {c:?}"))
        .0
}

fn max_position_error(run: &Run) -> f64 {
    run.records
        .iter()
        .map(|r| (r.p_s - r.p_sd).norm())
        .fold(0.0, f64::max)
}

#[test]
fn fig6_and_fig7_iom_discards_only_kappa_and_tracks_far_better_than_dmm() {
    let runs = experiment::run(Experiment::Fig6, None).unwrap();
    let rows: Vec<_> = runs.iter().map(|r| (experiment::summarise(r), r)).collect();
    let dmm = find(&rows, Method::Dmm, None);
    let iom = find(&rows, Method::Iom, None);
    assert_eq!(iom.steps, 23_400);
    // Fig. 6(b)/7(b): what IOM discards lies on κ.
    assert!(iom.kappa_alignment_max_rad <= 1e-9, "{iom:?}");
    // Fig. 7(a) vs 6(a): much smaller tracking error than DMM's.
    assert!(
        iom.tracking_error_rms_rad * 20.0 < dmm.tracking_error_rms_rad,
        "{iom:?} {dmm:?}"
    );
    assert!(iom.tracking_error_max_rad * 20.0 < dmm.tracking_error_max_rad);
    // The script does exercise the missing DoF (DMM is left with large errors) ...
    assert!(dmm.tracking_error_max_rad > 0.4);
    // ... and DMM discards nothing, by definition.
    assert_eq!(dmm.kappa_alignment_max_rad, 0.0);
    // "The DMM and the proposed IOM method share the same performance in terms of position
    // error": both small, and the same to within a millimetre.
    let (pd, pi) = (max_position_error(&runs[0]), max_position_error(&runs[1]));
    assert!(
        pd < 2e-3 && pi < 2e-3 && (pd - pi).abs() < 1e-3,
        "{pd} {pi}"
    );

    // Fig. 7 is the same IOM run.
    let fig7 = experiment::run(Experiment::Fig7, Some(2000)).unwrap();
    assert_eq!(fig7.len(), 1);
    assert_eq!(fig7[0].records[..], runs[1].records[..2000]);
}

#[test]
fn fig9_iom_works_in_every_configuration_and_epdm_x_only_where_kappa_is_x() {
    let runs = experiment::run(Experiment::Fig9, None).unwrap();
    assert_eq!(runs.len(), 9);
    let rows: Vec<_> = runs.iter().map(|r| (experiment::summarise(r), r)).collect();
    let epdm = Method::Epdm(EpdmAxis::X);
    for c in Configuration::ALL {
        let n = Some(c.number());
        let (dmm, iom) = (find(&rows, Method::Dmm, n), find(&rows, Method::Iom, n));
        assert!(iom.kappa_alignment_max_rad <= 1e-9, "{iom:?}");
        assert!(
            iom.tracking_error_rms_rad * 20.0 < dmm.tracking_error_rms_rad,
            "{iom:?} {dmm:?}"
        );
        assert!(iom.tracking_error_max_rad * 20.0 < dmm.tracking_error_max_rad);
        // Fig. 9(a)-(c): DMM has large errors in every configuration.
        assert!(dmm.tracking_error_max_rad > 0.2, "{dmm:?}");
    }
    let ep1 = find(&rows, epdm, Some(1));
    let ep2 = find(&rows, epdm, Some(2));
    let ep3 = find(&rows, epdm, Some(3));
    let iom1 = find(&rows, Method::Iom, Some(1));
    let iom3 = find(&rows, Method::Iom, Some(3));
    let dmm1 = find(&rows, Method::Dmm, Some(1));
    // Fig. 9(d): at configuration 1 κ happens to be x, so EPDM-x tracks like IOM.
    assert!(
        ep1.tracking_error_rms_rad < 1.5 * iom1.tracking_error_rms_rad,
        "{ep1:?} {iom1:?}"
    );
    assert!(ep1.tracking_error_max_rad < 1.5 * iom1.tracking_error_max_rad);
    assert!(ep1.tracking_error_rms_rad * 20.0 < dmm1.tracking_error_rms_rad);
    // Fig. 9(f): at configuration 3 (κ ⊥ x) EPDM-x fails: large tracking error ...
    assert!(
        ep3.tracking_error_rms_rad > 20.0 * iom3.tracking_error_rms_rad,
        "{ep3:?} {iom3:?}"
    );
    assert!(ep3.tracking_error_max_rad > 0.1, "{ep3:?}");
    // ... and (Fig. 9(d)(e)) what it discards is not along κ, more so as κ turns away
    // from x.
    assert!(ep3.kappa_alignment_max_rad > 1.0, "{ep3:?}");
    assert!(ep2.kappa_alignment_max_rad > 0.3, "{ep2:?}");
    assert!(ep1.kappa_alignment_max_rad < ep2.kappa_alignment_max_rad);
    assert!(ep2.kappa_alignment_max_rad < ep3.kappa_alignment_max_rad);
}

/// Why Fig. 8's configuration 3 turns q4 as well as q5 (see `robot` docs): with q5 = π/2
/// alone the base-frame κ is still x, so EPDM-x (which works on base-frame rotation
/// vectors) keeps its targets reachable — it does not fail there, only its discarded part
/// turns away from κ.
#[test]
fn epdm_x_does_not_fail_when_only_q5_turns() {
    use iom_viz::robot::TeleopMan;
    use iom_viz::session::SessionConfig;
    use iom_viz::session::script::{ROTATIONS, Script};
    let mut q0 = TeleopMan::HOME;
    q0[4] = std::f64::consts::FRAC_PI_2;
    let script = Script {
        name: "q5-only",
        p0: [0.1, -0.05, 0.2],
        r0: [0.2, -0.1, 0.3],
        q0,
        segments: &ROTATIONS,
    };
    let methods = [Method::Dmm, Method::Epdm(EpdmAxis::X), Method::Iom];
    let lanes = experiment::run_script(&script, SessionConfig::default(), &methods, None).unwrap();
    let s: Vec<_> = methods
        .iter()
        .zip(lanes)
        .map(|(m, records)| {
            experiment::summarise(&Run {
                experiment: Experiment::Fig9,
                configuration: None,
                method: *m,
                records,
            })
        })
        .collect();
    let (dmm, ep, iom) = (&s[0], &s[1], &s[2]);
    assert!(iom.kappa_alignment_max_rad <= 1e-9);
    assert!(
        ep.tracking_error_max_rad * 10.0 < dmm.tracking_error_max_rad,
        "{ep:?} {dmm:?}"
    );
    assert!(
        ep.tracking_error_rms_rad < 5.0 * iom.tracking_error_rms_rad,
        "{ep:?} {iom:?}"
    );
    assert!(ep.kappa_alignment_max_rad > 0.5, "{ep:?}");
    eprintln!("q5-only configuration 3: {ep:?}\n{iom:?}");
}
