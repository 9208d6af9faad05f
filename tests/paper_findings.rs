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

/// Summaries of DMM, EPDM-x and IOM on the rotation script from `q0`.
fn rotations_from(c: Configuration, q0: iom_viz::robot::Joints) -> Vec<RunSummary> {
    use iom_viz::session::SessionConfig;
    use iom_viz::session::script::{self, Script};
    let script = Script {
        q0,
        ..script::rotations(c)
    };
    let methods = Experiment::Fig9.methods();
    let lanes = experiment::run_script(&script, SessionConfig::default(), methods, None).unwrap();
    methods
        .iter()
        .zip(lanes)
        .map(|(m, records)| {
            experiment::summarise(&Run {
                experiment: Experiment::Fig9,
                configuration: Some(c),
                method: *m,
                records,
            })
        })
        .collect()
}

/// Fig. 9 in Fig. 8's configurations as eq 27 gives them (q5 = 0, π/4, π/2, q4 = 0):
/// IOM works everywhere and DMM nowhere, as in the paper; EPDM-x works at configuration 1
/// and, unlike the paper's Fig. 9(f), still keeps its targets reachable at configuration
/// 3, although the wrist-frame κ is ⊥ x there — only what it discards turns away from κ.
#[test]
fn fig9_iom_works_in_every_configuration_and_epdm_x_discards_off_kappa() {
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
        // EPDM-x's targets stay reachable in all three (the base-frame κ is x in all).
        let ep = find(&rows, epdm, n);
        assert!(
            ep.tracking_error_rms_rad * 20.0 < dmm.tracking_error_rms_rad,
            "{ep:?} {dmm:?}"
        );
        assert!(
            ep.tracking_error_max_rad * 10.0 < dmm.tracking_error_max_rad,
            "{ep:?} {dmm:?}"
        );
        assert!(
            ep.tracking_error_rms_rad < 5.0 * iom.tracking_error_rms_rad,
            "{ep:?} {iom:?}"
        );
        eprintln!(
            "fig9 configuration {}: {dmm:?}\n{ep:?}\n{iom:?}",
            c.number()
        );
    }
    let ep1 = find(&rows, epdm, Some(1));
    let ep2 = find(&rows, epdm, Some(2));
    let ep3 = find(&rows, epdm, Some(3));
    let iom1 = find(&rows, Method::Iom, Some(1));
    // Fig. 9(d): at configuration 1 κ happens to be x, so EPDM-x tracks like IOM.
    assert!(
        ep1.tracking_error_rms_rad < 1.5 * iom1.tracking_error_rms_rad,
        "{ep1:?} {iom1:?}"
    );
    assert!(ep1.tracking_error_max_rad < 1.5 * iom1.tracking_error_max_rad);
    // Fig. 9(d)(e): what EPDM-x discards is not along κ, more so as κ turns away from x.
    assert!(ep3.kappa_alignment_max_rad > 0.5, "{ep3:?}");
    assert!(ep2.kappa_alignment_max_rad > 0.3, "{ep2:?}");
    assert!(ep1.kappa_alignment_max_rad < ep2.kappa_alignment_max_rad);
    assert!(ep2.kappa_alignment_max_rad < ep3.kappa_alignment_max_rad);
}

/// The same runs with the wrist yaw turned as far as the pitch
/// (`Configuration::joints_with_wrist_yaw`: (q4, q5) = (0, 0), (π/4, π/4), (π/2, π/2)),
/// where κ is ⊥ x in the base frame too at configuration 3: there EPDM-x fails as in the
/// paper's Fig. 9(f), while IOM still discards only κ.
#[test]
fn epdm_x_fails_at_configuration_3_with_the_wrist_yaw() {
    let mut rows = Vec::new();
    for c in Configuration::ALL {
        let s = rotations_from(c, c.joints_with_wrist_yaw());
        let (dmm, ep, iom) = (&s[0], &s[1], &s[2]);
        assert!(iom.kappa_alignment_max_rad <= 1e-9, "{iom:?}");
        assert!(iom.tracking_error_rms_rad * 20.0 < dmm.tracking_error_rms_rad);
        eprintln!(
            "with the wrist yaw, configuration {}: {dmm:?}\n{ep:?}\n{iom:?}",
            c.number()
        );
        rows.push(s);
    }
    let (ep1, iom1) = (&rows[0][1], &rows[0][2]);
    let (ep3, iom3) = (&rows[2][1], &rows[2][2]);
    // Configuration 1 is the same pose as without the yaw.
    assert!(ep1.tracking_error_rms_rad < 1.5 * iom1.tracking_error_rms_rad);
    // Fig. 9(f): large tracking error at configuration 3 ...
    assert!(
        ep3.tracking_error_rms_rad > 20.0 * iom3.tracking_error_rms_rad,
        "{ep3:?} {iom3:?}"
    );
    assert!(ep3.tracking_error_max_rad > 0.1, "{ep3:?}");
    // ... and what it discards is far from κ.
    assert!(ep3.kappa_alignment_max_rad > 1.0, "{ep3:?}");
}

/// Why the wrist yaw decides EPDM-x's fate (docs/robot-and-experiments.md): EPDM holds the
/// x component of the slave's rotation vector ω_s (eq 32) and takes the rest from the
/// master, so the one rotation it leaves to the slave is the one that moves ω_s along x:
/// in the wrist frame d = J_r(ω_s) x (SO(3)'s right Jacobian), found here by differencing
/// log(R_sᵀ exp(ω_s + h x)). The paper's "κ has no component on the predefined DoF" is
/// κ·d = 0 at R_s = I, where d = x; away from the identity d turns. The expected cosines
/// are |κ·J_r(ω_s)x| / ‖J_r(ω_s)x‖ from the closed form of J_r, evaluated independently.
#[test]
fn the_rotation_epdm_x_leaves_to_the_slave_turns_away_from_kappa_with_the_yaw() {
    use iom_viz::geometry::so3;
    use iom_viz::robot::TeleopMan;
    use nalgebra::Vector3;
    let m = TeleopMan::default();
    let cosine = |q: &iom_viz::robot::Joints| {
        let r = m.fk(q).r;
        let w = so3::log(&r);
        let h = 1e-6;
        let plus = so3::log(&(r.inverse() * so3::exp(&(w + h * Vector3::x()))));
        let minus = so3::log(&(r.inverse() * so3::exp(&(w - h * Vector3::x()))));
        let d = (plus - minus) / (2.0 * h);
        m.kappa(q).dot(&d).abs() / d.norm()
    };
    for (c, q5_only, yawed) in [
        (Configuration::One, 1.0, 1.0),
        (Configuration::Two, 0.923880, 0.834384),
        // d = (1, 0, −1)/θ at q5 = θ = π/2 alone: exactly 1/√2.
        (
            Configuration::Three,
            std::f64::consts::FRAC_1_SQRT_2,
            0.245376,
        ),
    ] {
        let (a, b) = (cosine(&c.joints()), cosine(&c.joints_with_wrist_yaw()));
        assert!((a - q5_only).abs() < 1e-5, "{c:?}: {a}");
        assert!((b - yawed).abs() < 1e-5, "{c:?}: {b}");
    }
}
