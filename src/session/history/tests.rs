//! Unit tests of the history.

use super::*;
use crate::geometry::EpdmAxis;
use crate::session::script;

/// A record at time t whose e_track.x is `v` (the rest from a real step).
fn rec(t: f64, v: f64) -> StepRecord {
    let s = script::free_motion();
    let mut session = Session::new(SessionConfig::default(), &[Method::Iom], s.q0).unwrap();
    session.step(&s.sample(0.0)).unwrap();
    let mut r = *session.lanes()[0].last().unwrap();
    r.t = t;
    r.e_track.x = v;
    r
}

#[test]
fn ring_wraps_and_keeps_the_newest_in_order() {
    let mut h = History::new(&[Method::Iom], 5);
    let base = rec(0.0, 0.0);
    for k in 0..12 {
        let mut r = base;
        r.t = k as f64;
        r.e_track.x = k as f64;
        h.record(0, &r);
    }
    assert_eq!(h.len(0), 5);
    let w = h.window(0, f64::NEG_INFINITY, f64::INFINITY);
    let ts: Vec<f64> = w.iter().map(|s| s.t).collect();
    assert_eq!(ts, vec![7.0, 8.0, 9.0, 10.0, 11.0]);
    assert_eq!(h.t_start(), Some(7.0));
    assert_eq!(h.t_end(), Some(11.0));
    assert_eq!(h.last(0).unwrap().e_track[0], 11.0);
    // The buffer never grows past its capacity (no allocation after construction).
    assert_eq!(h.lanes[0].ring.buf.capacity(), 5);
    assert!(std::mem::size_of::<Sample>() <= 80);
}

#[test]
fn window_is_closed_and_survives_wrap() {
    let mut h = History::new(&[Method::Iom, Method::Dmm], 100);
    let base = rec(0.0, 0.0);
    for k in 0..250 {
        let mut r = base;
        r.t = k as f64 * 0.01;
        h.record(0, &r);
        h.record(1, &r);
    }
    // Kept: k = 150..249, t = 1.50..2.49.
    let w = h.window(0, 1.6, 1.7);
    assert_eq!(w.len(), 11, "both ends included");
    assert!((w.get(0).unwrap().t - 1.6).abs() < 1e-12);
    assert!((w.get(10).unwrap().t - 1.7).abs() < 1e-12);
    assert!(w.get(11).is_none());
    assert_eq!(h.window(0, 0.0, 1.0).len(), 0, "older than the ring");
    assert_eq!(h.window(0, 3.0, 2.0).len(), 0, "empty interval");
    assert_eq!(h.window(7, 0.0, 9.0).len(), 0, "unknown lane");
    let r = h.recent(1, 0.095);
    assert_eq!(r.len(), 10);
    assert!((r.get(9).unwrap().t - 2.49).abs() < 1e-12);
}

#[test]
fn time_going_back_restarts_the_lane_and_bad_records_are_dropped() {
    let mut h = History::new(&[Method::Iom], 10);
    for k in 0..5 {
        h.record(0, &rec(k as f64, 0.0));
    }
    h.record(0, &rec(1.5, 0.0));
    assert_eq!(h.len(0), 1);
    h.record(3, &rec(2.0, 0.0));
    h.record(0, &rec(f64::NAN, 0.0));
    assert_eq!(h.dropped, 2);
    assert_eq!(h.len(0), 1);
    h.clear();
    assert!(h.is_empty());
    assert_eq!(h.t_end(), None);
}

#[test]
fn decimation_keeps_extremes_and_bounds_the_point_count() {
    let n = 60_000;
    let mut h = History::new(&[Method::Iom], n);
    let base = rec(0.0, 0.0);
    for k in 0..n {
        let mut r = base;
        r.t = k as f64 * 1e-3;
        // A slow sine with two one-sample spikes.
        r.e_track.x = match k {
            12_345 => 5.0,
            45_678 => -4.0,
            _ => (k as f64 * 1e-3).sin() * 0.1,
        };
        h.record(0, &r);
    }
    let w = h.window(0, 0.0, 60.0);
    assert_eq!(w.len(), n);
    let d = w.decimated(Series::Track(0), 2_000);
    assert!(d.len() <= 2_000 && d.len() >= 1_000, "{}", d.len());
    assert!(
        d.iter()
            .any(|p| p[1] == 5.0f32 as f64 && (p[0] - 12.345).abs() < 1e-9)
    );
    assert!(
        d.iter()
            .any(|p| p[1] == -4.0 && (p[0] - 45.678).abs() < 1e-9)
    );
    assert!(d.windows(2).all(|p| p[0][0] < p[1][0]), "time order");
    assert!(d.iter().all(|p| p[0].is_finite() && p[1].is_finite()));
    // One pass over several series gives the same lines as one pass each.
    let many = w.decimated_many(&[Series::Track(1), Series::Track(0)], 2_000);
    assert_eq!(many[1], d);
    assert_eq!(many[0], w.decimated(Series::Track(1), 2_000));
    // Small windows come back whole.
    let w = h.window(0, 1.0, 1.5);
    assert_eq!(w.decimated(Series::Track(0), 2_000).len(), 501);

    // Across the wrap of a ring: each bucket's min and max against a direct search.
    let mut h = History::new(&[Method::Iom], 1000);
    for k in 0..2_537 {
        let mut r = base;
        r.t = k as f64;
        r.e_track.x = ((k * 7919) % 1013) as f64;
        h.record(0, &r);
    }
    let w = h.window(0, 0.0, 1e9);
    let all: Vec<[f64; 2]> = w.iter().map(|s| [s.t, s.e_track[0] as f64]).collect();
    let d = w.decimated(Series::Track(0), 100);
    assert!(d.len() <= 100);
    for b in 0..50 {
        let bucket = &all[b * 1000 / 50..(b + 1) * 1000 / 50];
        let max = bucket.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        let min = bucket.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        let (t0, t1) = (bucket[0][0], bucket[bucket.len() - 1][0]);
        let inside: Vec<f64> = d
            .iter()
            .filter(|p| p[0] >= t0 && p[0] <= t1)
            .map(|p| p[1])
            .collect();
        assert!(inside.contains(&max) && inside.contains(&min), "bucket {b}");
    }
}

#[test]
fn long_windows_decimate_from_block_summaries() {
    // 50 000 samples kept of 137 777 pushed (the ring and the blocks have wrapped);
    // windows long enough for the block path (a block or more per bucket).
    let mut h = History::new(&[Method::Iom], 50_000);
    let base = rec(0.0, 0.0);
    for k in 0..137_777u64 {
        let mut r = base;
        r.t = k as f64 * 1e-3;
        r.e_track.x = match k {
            100_003 => 9.0,
            120_017 => -7.0,
            _ => ((k * 7919) % 1013) as f64 * 1e-3,
        };
        r.theta_min = (k % 3 != 0).then_some(k as f64 * 1e-6);
        h.record(0, &r);
    }
    let exact = |t0: f64, t1: f64, f: Series| {
        let w = h.window(0, t0, t1);
        let vals: Vec<f64> = w.iter().filter_map(|s| f.value(s)).collect();
        (
            vals.iter().copied().fold(f64::INFINITY, f64::min),
            vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    for (t0, t1) in [
        (0.0, 1e9),
        (88.7771, 137.0003),
        (99.9995, 120.0165),
        (100.0035, 130.0),
    ] {
        let w = h.window(0, t0, t1);
        assert!(w.len() >= 20_000);
        for f in [Series::Track(0), Series::ThetaMin] {
            let d = w.decimated(f, 200);
            assert!(d.len() <= 200 && d.len() > 100, "{}", d.len());
            assert!(d.windows(2).all(|p| p[0][0] < p[1][0]), "time order");
            // Every point is a real sample of the window.
            for p in &d {
                let s = h.window(0, p[0], p[0]).get(0).expect("a sample at t");
                assert_eq!(f.value(s), Some(p[1]));
                assert!(p[0] >= t0 && p[0] <= t1);
            }
            let (lo, hi) = exact(t0, t1, f);
            let dl = d.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
            let dh = d.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
            assert_eq!((dl, dh), (lo, hi), "{f:?} {t0}..{t1}");
        }
    }
    // The spikes survive.
    let d = h.window(0, 0.0, 1e9).decimated(Series::Track(0), 200);
    assert!(d.contains(&[100.003, 9.0]) && d.contains(&[120.017, -7.0]));
}

#[test]
fn series_without_values_are_empty_and_never_nan() {
    let mut h = History::new(&[Method::Epdm(EpdmAxis::X), Method::Iom], 1000);
    let s = script::free_motion();
    let n = fill_from_script(
        &mut h,
        &s,
        SessionConfig::default(),
        &[Method::Epdm(EpdmAxis::X), Method::Iom],
        0.5,
    )
    .unwrap();
    assert_eq!(n, 500);
    let w = h.window(0, 0.0, 1.0);
    assert_eq!(w.len(), 500);
    assert!(w.decimated(Series::ThetaMin, 100).is_empty());
    assert!(w.decimated(Series::Margin, 100).is_empty());
    let w = h.window(1, 0.0, 1.0);
    for series in [
        Series::Track(0),
        Series::Bias(1),
        Series::MasterSlave(2),
        Series::KappaBar(0),
        Series::ThetaMin,
        Series::Margin,
    ] {
        let d = w.decimated(series, 100);
        assert!(!d.is_empty(), "{series:?}");
        assert!(d.iter().all(|p| p[1].is_finite()), "{series:?}");
    }
    // A NaN that got in is skipped, not drawn.
    let mut bad = rec(1.0, f64::NAN);
    bad.e_track.y = 0.5;
    h.record(1, &bad);
    let w = h.window(1, 0.9, 1.1);
    assert!(w.decimated(Series::Track(0), 100).is_empty());
    assert_eq!(w.decimated(Series::Track(1), 100), vec![[1.0, 0.5]]);
}

#[test]
fn samples_match_the_records() {
    let s = script::free_motion();
    let methods = [Method::Dmm, Method::Iom];
    let cfg = SessionConfig::default();
    let mut h = History::new(&methods, 5000);
    fill_from_script(&mut h, &s, cfg.clone(), &methods, 2.0).unwrap();
    let runs = crate::experiment::run_script(&s, cfg, &methods, Some(2000)).expect("same run");
    for (lane, recs) in runs.iter().enumerate() {
        let w = h.window(lane, 0.0, 10.0);
        assert_eq!(w.len(), recs.len());
        for (smp, r) in w.iter().zip(recs) {
            assert_eq!(smp.t, r.t);
            for i in 0..3 {
                assert!((smp.e_track[i] as f64 - r.e_track[i]).abs() < 1e-6);
                assert!((smp.e_bias[i] as f64 - r.e_bias[i]).abs() < 1e-6);
                assert!((smp.kappa_bar[i] as f64 - r.kappa_bar[i]).abs() < 1e-6);
            }
            assert_eq!(smp.margin.is_some(), lane == 1);
        }
    }
}

#[test]
fn csv_of_a_known_window() {
    let mut h = History::new(&[Method::Dmm, Method::Iom], 100);
    let base = rec(0.0, 0.0);
    for k in 0..20 {
        let mut r = base;
        r.t = k as f64 * 0.5;
        r.e_track = nalgebra::Vector3::new(k as f64, 0.25, -0.5);
        r.theta_min = Some(0.125);
        r.degenerate_margin = None;
        h.record(0, &r);
        r.degenerate_margin = Some(2.5);
        h.record(1, &r);
    }
    let csv = h.to_csv(&[0, 1], 2.0, 3.0);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], CSV_HEADER);
    assert!(lines[0].contains("t[s]") && lines[0].contains("margin[rad]"));
    assert_eq!(lines.len(), 1 + 2 * 3, "t = 2.0, 2.5, 3.0 for both lanes");
    let cols = CSV_HEADER.split(',').count();
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), cols, "{l}");
    }
    let row: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(&row[..6], &["0", "dmm", "2", "4.0", "0.25", "-0.5"]);
    assert_eq!(row[15], "0.125");
    assert_eq!(row[16], "", "DMM has no margin");
    assert_eq!(row[17], "regular");
    let row: Vec<&str> = lines[6].split(',').collect();
    assert_eq!(&row[..4], &["1", "iom", "3", "6.0"]);
    assert_eq!(row[16], "2.5");
    // Tiny values are written with an exponent, not 20 zeros.
    let mut r = base;
    r.t = 10.0;
    r.e_track.x = 5.4e-21;
    h.record(0, &r);
    let csv = h.to_csv(&[0], 10.0, 10.0);
    assert_eq!(
        csv.lines().nth(1).unwrap().split(',').nth(3),
        Some("5.4e-21")
    );
    // Only the lanes asked for.
    assert_eq!(h.to_csv(&[1], 2.0, 3.0).lines().count(), 4);
}

#[test]
fn set_methods_keeps_or_rebuilds() {
    let mut h = History::new(&[Method::Iom], 10);
    h.record(0, &rec(0.0, 0.0));
    h.set_methods(&[Method::Iom]);
    assert_eq!(h.len(0), 1);
    h.set_methods(&[Method::Iom, Method::Dmm]);
    assert_eq!(h.lanes(), 2);
    assert!(h.is_empty());
    assert_eq!(h.lane_name(1), "dmm");
    assert_eq!(h.lane_name(9), "?");
}

proptest::proptest! {
    /// Pixel-column decimation against a brute-force scan: in every column the points
    /// drawn are at most two, lie in the column, and carry exactly the smallest and the
    /// largest finite value of the raw samples in it (none where it has none), also
    /// after the ring wrapped and where columns span many summary blocks.
    #[test]
    fn columns_match_a_brute_force_scan(
        cap in 1usize..700,
        steps in proptest::collection::vec((0u8..4, -100i32..100, 0u8..20), 1..900),
        a in -0.2f64..1.2,
        span in 0.0f64..1.2,
        columns in 1usize..60,
    ) {
        let mut h = History::new(&[Method::Iom], cap);
        let base = rec(0.0, 0.0);
        let mut t = 0.0;
        for &(gap, v, nan) in &steps {
            // Gaps of 0 (equal times) to 3 steps; now and then a missing value.
            t += f64::from(gap) * 1e-3;
            let mut r = base;
            r.t = t;
            r.e_track.x = if nan == 0 { f64::NAN } else { f64::from(v) * 0.01 };
            h.record(0, &r);
        }
        let t_end = h.t_end().unwrap();
        let (t0, t1) = (a * t_end, (a + span) * t_end);
        let w = h.window(0, t0, t1);
        let series = [Series::Track(0), Series::ThetaMin, Series::Track(1)];
        let mut out = vec![vec![[9.0, 9.0]]; 3];
        w.columns_into(&series, t0, t1, columns, &mut out);
        let all = h.window(0, f64::NEG_INFINITY, f64::INFINITY);
        let dt = (t1 - t0) / columns as f64;
        for (k, &f) in series.iter().enumerate() {
            let mut drawn = 0;
            for c in 0..columns {
                let lo = t0 + c as f64 * dt;
                let hi = t0 + (c + 1) as f64 * dt;
                let last = c + 1 == columns;
                let inside = |t: f64| t >= lo && (t < hi || (last && t <= t1));
                let vals: Vec<f64> = all.iter().filter(|s| inside(s.t)).filter_map(|s| f.value(s)).collect();
                let pts: Vec<[f64; 2]> = out[k].iter().copied().filter(|p| inside(p[0])).collect();
                drawn += pts.len();
                proptest::prop_assert!(pts.len() <= 2);
                if vals.is_empty() {
                    proptest::prop_assert!(pts.is_empty(), "column {c}: {pts:?}");
                } else {
                    let min = vals.iter().copied().fold(f64::INFINITY, f64::min);
                    let max = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let pmin = pts.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
                    let pmax = pts.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
                    proptest::prop_assert_eq!((pmin, pmax), (min, max), "column {}", c);
                    proptest::prop_assert_eq!(pts.len(), if min == max { pts.len() } else { 2 });
                }
            }
            // Nothing outside [t0, t1], and in time order.
            proptest::prop_assert_eq!(drawn, out[k].len());
            proptest::prop_assert!(out[k].windows(2).all(|p| p[0][0] <= p[1][0]));
        }
    }
}

/// Columns and the block summaries: a 60 s window of 60k samples onto 400 columns gives
/// the same points as scanning sample by sample (the summaries are only a shortcut).
#[test]
fn columns_from_blocks_equal_the_raw_scan() {
    let n = 60_000;
    let mut h = History::new(&[Method::Iom], n);
    let base = rec(0.0, 0.0);
    for k in 0..n + 1234 {
        let mut r = base;
        r.t = k as f64 * 1e-3;
        r.e_track.x = ((k * 7919) % 1000) as f64 * 1e-3 - 0.5;
        h.record(0, &r);
    }
    let (t0, t1) = (h.t_start().unwrap(), h.t_end().unwrap());
    let w = h.window(0, t0, t1);
    let mut out = vec![Vec::new()];
    w.columns_into(&[Series::Track(0)], t0, t1, 400, &mut out);
    assert!(
        out[0].len() <= 800 && out[0].len() > 700,
        "{}",
        out[0].len()
    );
    let dt = (t1 - t0) / 400.0;
    for c in 0..400 {
        let (lo, hi) = (t0 + c as f64 * dt, t0 + (c + 1) as f64 * dt);
        let vals: Vec<f64> = w
            .iter()
            .filter(|s| s.t >= lo && (s.t < hi || (c == 399 && s.t <= t1)))
            .filter_map(|s| Series::Track(0).value(s))
            .collect();
        let pts: Vec<f64> = out[0]
            .iter()
            .filter(|p| p[0] >= lo && (p[0] < hi || c == 399))
            .map(|p| p[1])
            .collect();
        let min = vals.iter().copied().fold(f64::INFINITY, f64::min);
        let max = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(pts.contains(&min) && pts.contains(&max), "column {c}");
    }
}
