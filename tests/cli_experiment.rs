//! `iom-viz experiment` writes the CSVs, the figures and the summaries.

use std::path::PathBuf;
use std::process::Command;

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("iom-viz-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn str_of(v: &serde_json::Value) -> &str {
    v.as_str().unwrap()
}

/// Rotation angle of the quaternion a*·b, 2·atan2(‖imag‖, |w|), with its imaginary part.
fn between(a: &[f64], b: &[f64]) -> (f64, [f64; 3]) {
    let (aw, ax, ay, az) = (a[0], -a[1], -a[2], -a[3]);
    let (bw, bx, by, bz) = (b[0], b[1], b[2], b[3]);
    let w = aw * bw - ax * bx - ay * by - az * bz;
    let v = [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (2.0 * n.atan2(w.abs()), v)
}

/// (RMS and max of d∠(R_s, R_sd), max angle between log(R_mᵀR_sd) and ±κ where that log
/// is longer than 1e-6) over the rows of one run's CSV: the definitions of summary.json.
fn summary_from_csv(csv: &str) -> (f64, f64, f64) {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let quat = |row: &[f64], prefix: &str| -> Vec<f64> {
        ["w", "x", "y", "z"]
            .iter()
            .map(|c| row[col(&format!("{prefix}_{c}"))])
            .collect()
    };
    let (mut sq, mut max, mut align, mut n) = (0.0, 0.0f64, 0.0f64, 0usize);
    for l in lines {
        // Non-numeric fields (the status) are never read below.
        let row: Vec<f64> = l
            .split(',')
            .map(|f| f.parse().unwrap_or(f64::NAN))
            .collect();
        let (r_s, r_sd, r_m) = (quat(&row, "r_s"), quat(&row, "r_sd"), quat(&row, "r_m"));
        let (e, _) = between(&r_s, &r_sd);
        sq += e * e;
        max = max.max(e);
        n += 1;
        // log(R_mᵀR_sd) is parallel to the imaginary part of q_m*·q_sd.
        let (angle, v) = between(&r_m, &r_sd);
        if angle > 1e-6 {
            let k = [
                row[col("kappa_x")],
                row[col("kappa_y")],
                row[col("kappa_z")],
            ];
            let dot = v[0] * k[0] + v[1] * k[1] + v[2] * k[2];
            let cross = [
                v[1] * k[2] - v[2] * k[1],
                v[2] * k[0] - v[0] * k[2],
                v[0] * k[1] - v[1] * k[0],
            ];
            let c = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
            align = align.max(c.atan2(dot.abs()));
        }
    }
    ((sq / n as f64).sqrt(), max, align)
}

#[test]
fn experiment_all_writes_every_file() {
    let dir = out_dir("all");
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        // 2 s: the scripted master has started moving in the fig9 runs.
        .args(["experiment", "all", "--max-steps", "2000", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let mut stems = vec!["fig6_dmm".to_string(), "fig6_iom".into(), "fig7_iom".into()];
    for c in 1..=3 {
        for m in ["dmm", "epdm-x", "iom"] {
            stems.push(format!("fig9_config{c}_{m}"));
        }
    }
    for s in &stems {
        let csv = std::fs::read_to_string(dir.join(format!("{s}.csv"))).unwrap();
        let lines: Vec<_> = csv.lines().collect();
        assert_eq!(lines.len(), 2001, "{s}");
        assert!(lines[0].starts_with("t,p_m_x"));
        let cols = lines[0].split(',').count();
        assert!(lines.iter().all(|l| l.split(',').count() == cols), "{s}");
        // Every number parses back.
        for l in &lines[1..] {
            for (i, f) in l.split(',').enumerate() {
                if i != 31 && !f.is_empty() {
                    f.parse::<f64>().unwrap_or_else(|_| panic!("{s}: {f}"));
                }
            }
        }
    }
    for f in ["fig6", "fig7", "fig9"] {
        let png = std::fs::read(dir.join(format!("{f}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let svg = std::fs::read_to_string(dir.join(format!("{f}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("log(R"), "{f}.svg");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), stems.len());
    let keys = [
        "experiment",
        "configuration",
        "method",
        "tracking_error_rms_rad",
        "tracking_error_max_rad",
        "kappa_alignment_max_rad",
        "steps",
    ];
    for r in runs {
        let o = r.as_object().unwrap();
        assert_eq!(o.len(), keys.len());
        for k in keys {
            assert!(o.contains_key(k), "{k}");
        }
        assert_eq!(r["steps"], 2000);
    }
    // The summary agrees with the poses in the CSVs, recomputed here from the quaternion
    // columns rather than from the e_track / e_bias columns the CLI also writes.
    for r in runs {
        let stem = match r["configuration"].as_u64() {
            Some(c) => format!(
                "{}_config{c}_{}",
                str_of(&r["experiment"]),
                str_of(&r["method"])
            ),
            None => format!("{}_{}", str_of(&r["experiment"]), str_of(&r["method"])),
        };
        let csv = std::fs::read_to_string(dir.join(format!("{stem}.csv"))).unwrap();
        let (rms, max, align) = summary_from_csv(&csv);
        let got = |k: &str| r[k].as_f64().unwrap();
        // Measured: at most 1 ulp (5.6e-17 on errors up to 0.4 rad, 2.2e-16 on angles
        // up to 1.55 rad); the CSV numbers round-trip exactly, so only the two ways of
        // computing the angle differ.
        assert!(
            (got("tracking_error_rms_rad") - rms).abs() <= 1e-15,
            "{stem} rms {rms}"
        );
        assert!(
            (got("tracking_error_max_rad") - max).abs() <= 1e-15,
            "{stem} max {max}"
        );
        assert!(
            (got("kappa_alignment_max_rad") - align).abs() <= 1e-15,
            "{stem} align {align}"
        );
        if stem == "fig9_config1_dmm" {
            // The master has moved by then, so the comparison is not between zeros.
            assert!(max > 0.1, "{stem}: {max}");
        }
        if stem == "fig9_config3_epdm-x" {
            // Section VI-C: at configuration 3 EPDM-x discards a rotation far from ±κ
            // (measured 0.89 rad with the configuration of eq 27).
            assert!(align > 0.5, "{stem}: {align}");
        }
    }
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert_eq!(
        md.lines().filter(|l| l.starts_with("| fig")).count(),
        stems.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_experiment_is_a_clear_error() {
    let dir = out_dir("bad");
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .args(["experiment", "fig8", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("unknown experiment") && err.contains("fig9"),
        "{err}"
    );
}
