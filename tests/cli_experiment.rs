//! `iom-viz experiment` writes the CSVs, the figures and the summaries.

use std::path::PathBuf;
use std::process::Command;

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("iom-viz-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn experiment_all_writes_every_file() {
    let dir = out_dir("all");
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .args(["experiment", "all", "--max-steps", "400", "--out"])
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
        assert_eq!(lines.len(), 401, "{s}");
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
        assert_eq!(r["steps"], 400);
    }
    let r = runs
        .iter()
        .find(|r| r["experiment"] == "fig9" && r["configuration"] == 3 && r["method"] == "epdm-x")
        .unwrap();
    assert!(r["tracking_error_max_rad"].as_f64().unwrap() >= 0.0);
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
