//! Where a replay goes: JSON Lines, CSV or our MCAP, one [`ReplaySink`] each.
//!
//! JSON Lines and CSV have one line per sample per method, with `iom-viz map`'s field names
//! (`r_sd`, `p_sd`, `theta_min`, `distance`, `degenerate`) plus `stamp_ns` (the master
//! sample's header stamp), `log_time_ns` (when it was received or logged), `method`, `p_m`
//! and `r_m` (raw, as recorded), `p_m_comp` and `r_m_comp` (after eq 30), `r_s` (the slave
//! before this step: what the mapping saw), `kappa`, `q` (session engine; empty
//! otherwise), `status`, `degenerate_margin` and `tracking_error` (‖log(R_sᵀR_sd)‖ after
//! the step). Quaternions are [w, x, y, z]; SI units, radians.

use std::io::{Seek, Write};

use nalgebra::Vector3;
use serde::Serialize;

use super::mcap_native::{LaneOutput, McapFileError, McapRecorder};
use crate::geometry::{Degeneracy, so3};
use crate::recording::Item;
use crate::recording::replay::{Marker, MarkerKind, ReplaySink, ReplayStep};
use crate::recording::wxyz;

/// The fields of one output line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row<'a> {
    /// Header stamp of the master sample, ns.
    pub stamp_ns: i64,
    /// Receive / log time, ns.
    pub log_time_ns: u64,
    /// Method.
    pub method: &'a str,
    /// Raw master position.
    pub p_m: [f64; 3],
    /// Raw master orientation [w, x, y, z] as recorded.
    pub r_m: [f64; 4],
    /// Master position after eq 30.
    pub p_m_comp: [f64; 3],
    /// Master orientation after eq 30.
    pub r_m_comp: [f64; 4],
    /// The slave's orientation before the step.
    pub r_s: [f64; 4],
    /// κ, wrist frame.
    pub kappa: [f64; 3],
    /// Joints after the step (session engine).
    pub q: Option<[f64; 5]>,
    /// R_sd.
    pub r_sd: [f64; 4],
    /// p_sd.
    pub p_sd: [f64; 3],
    /// θ_min (IOM, DMM), `null` for EPDM.
    pub theta_min: Option<f64>,
    /// d∠(R_s, R_sd), rad.
    pub distance: f64,
    /// Whether the IOM foot of perpendicular was degenerate.
    pub degenerate: bool,
    /// Degeneracy status.
    pub status: Degeneracy,
    /// π − d∠(R_s, R⊥) (IOM).
    pub degenerate_margin: Option<f64>,
    /// ‖log(R_sᵀR_sd)‖ after the step, rad.
    pub tracking_error: f64,
}

fn xyz(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl<'a> Row<'a> {
    /// The row of one replayed step.
    pub fn of(s: &'a ReplayStep<'a>) -> Self {
        let out = s.out;
        let tracking_error = match s.record {
            Some(r) => r.tracking_error(),
            None => so3::distance(&out.r_s, &out.map.r_sd),
        };
        Row {
            stamp_ns: s.master.stamp_ns,
            log_time_ns: s.log_time_ns,
            method: s.method.name(),
            p_m: s.master.p,
            r_m: s.master.r_wxyz,
            p_m_comp: xyz(&out.p_m),
            r_m_comp: wxyz(&out.r_m),
            r_s: wxyz(&s.r_s_before),
            kappa: xyz(&out.kappa.into_inner()),
            q: s.record.map(|r| [r.q[0], r.q[1], r.q[2], r.q[3], r.q[4]]),
            r_sd: wxyz(&out.map.r_sd),
            p_sd: xyz(&out.map.p_sd),
            theta_min: out.map.theta_min,
            distance: out.map.distance,
            degenerate: out.map.status == Degeneracy::Degenerate,
            status: out.map.status,
            degenerate_margin: out.map.degenerate_margin,
            tracking_error,
        }
    }
}

/// The CSV header line (the [`Row`] fields, arrays as `name_0`, `name_1`, …).
pub fn csv_header() -> String {
    let mut cols: Vec<String> = vec!["stamp_ns".into(), "log_time_ns".into(), "method".into()];
    let arr = |cols: &mut Vec<String>, name: &str, n: usize| {
        for i in 0..n {
            cols.push(format!("{name}_{i}"));
        }
    };
    arr(&mut cols, "p_m", 3);
    arr(&mut cols, "r_m", 4);
    arr(&mut cols, "p_m_comp", 3);
    arr(&mut cols, "r_m_comp", 4);
    arr(&mut cols, "r_s", 4);
    arr(&mut cols, "kappa", 3);
    arr(&mut cols, "q", 5);
    arr(&mut cols, "r_sd", 4);
    arr(&mut cols, "p_sd", 3);
    for c in [
        "theta_min",
        "distance",
        "degenerate",
        "status",
        "degenerate_margin",
        "tracking_error",
    ] {
        cols.push(c.into());
    }
    cols.join(",")
}

fn csv_line(r: &Row<'_>, out: &mut String) {
    use std::fmt::Write as _;
    let num = |out: &mut String, x: f64| {
        let _ = write!(out, ",{x:?}");
    };
    let _ = write!(out, "{},{},{}", r.stamp_ns, r.log_time_ns, r.method);
    for a in [
        &r.p_m[..],
        &r.r_m,
        &r.p_m_comp,
        &r.r_m_comp,
        &r.r_s,
        &r.kappa,
    ] {
        for &x in a {
            num(out, x);
        }
    }
    match r.q {
        Some(q) => q.iter().for_each(|&x| num(out, x)),
        None => out.push_str(",,,,,"),
    }
    for a in [&r.r_sd[..], &r.p_sd] {
        for &x in a {
            num(out, x);
        }
    }
    let opt = |out: &mut String, x: Option<f64>| match x {
        Some(x) => num(out, x),
        None => out.push(','),
    };
    opt(out, r.theta_min);
    num(out, r.distance);
    let status = match r.status {
        Degeneracy::Regular => "regular",
        Degeneracy::NearDegenerate => "near_degenerate",
        Degeneracy::Degenerate => "degenerate",
    };
    let _ = write!(out, ",{},{status}", r.degenerate);
    opt(out, r.degenerate_margin);
    num(out, r.tracking_error);
    out.push('\n');
}

/// Rows as text, JSON Lines or CSV. Write errors are kept and reported by
/// [`TextSink::finish`] (a sink cannot fail a step).
pub struct TextSink<W: Write> {
    out: W,
    csv: bool,
    line: String,
    error: Option<std::io::Error>,
    rows: u64,
}

impl<W: Write> TextSink<W> {
    /// JSON Lines.
    pub fn jsonl(out: W) -> Self {
        Self {
            out,
            csv: false,
            line: String::with_capacity(1024),
            error: None,
            rows: 0,
        }
    }

    /// CSV, header first.
    pub fn csv(mut out: W) -> Self {
        let error = writeln!(out, "{}", csv_header()).err();
        Self {
            out,
            csv: true,
            line: String::with_capacity(1024),
            error,
            rows: 0,
        }
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flush; the first write error, if any.
    pub fn finish(mut self) -> std::io::Result<W> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: Write> ReplaySink for TextSink<W> {
    fn step(&mut self, step: &ReplayStep<'_>) {
        if self.error.is_some() {
            return;
        }
        let row = Row::of(step);
        self.line.clear();
        if self.csv {
            csv_line(&row, &mut self.line);
        } else {
            // Row has no map with non-string keys and no non-finite floats reach it (the
            // replay refuses them), so serialisation cannot fail.
            if let Ok(s) = serde_json::to_string(&row) {
                self.line.push_str(&s);
            }
            self.line.push('\n');
        }
        if let Err(e) = self.out.write_all(self.line.as_bytes()) {
            self.error = Some(e);
        } else {
            self.rows += 1;
        }
    }
}

/// A replay written as our MCAP: the input as it came (master samples, joint states,
/// clutches: replaying the file again gives the same steps), each lane's outputs.
pub struct McapSink<W: Write + Seek> {
    rec: McapRecorder<W>,
    error: Option<McapFileError>,
    last_sample: Option<u64>,
    seq: u64,
}

impl<W: Write + Seek> McapSink<W> {
    /// Around a recorder made with the replay's method names as lanes.
    pub fn new(rec: McapRecorder<W>) -> Self {
        Self {
            rec,
            error: None,
            last_sample: None,
            seq: 0,
        }
    }

    /// Write the summary; the first error, if any.
    pub fn finish(self) -> Result<W, McapFileError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.rec.finish()
    }
}

impl<W: Write + Seek> ReplaySink for McapSink<W> {
    fn input(&mut self, item: &Item) {
        if self.error.is_none()
            && let Err(e) = self.rec.item(item)
        {
            self.error = Some(e);
        }
    }

    fn step(&mut self, s: &ReplayStep<'_>) {
        if self.error.is_some() {
            return;
        }
        if self.last_sample != Some(s.sample) {
            self.last_sample = Some(s.sample);
            self.seq += 1;
        }
        let o = s.out;
        let r = {
            self.rec.output(
                s.log_time_ns,
                s.method.name(),
                &LaneOutput {
                    stamp_ns: s.master.stamp_ns,
                    seq: self.seq,
                    p_m: o.p_m,
                    r_m: o.r_m,
                    p_sd: o.map.p_sd,
                    r_sd: o.map.r_sd,
                    p_s: o.p_s,
                    r_s: o.r_s,
                    theta_min: o.map.theta_min,
                    kappa: xyz(&o.kappa.into_inner()),
                    kappa_singular: o.kappa_singular,
                    distance: o.map.distance,
                    degenerate_margin: o.map.degenerate_margin,
                    status: o.map.status,
                    stale: false,
                },
                0,
            )
        };
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    fn marker(&mut self, m: &Marker) {
        if self.error.is_some() {
            return;
        }
        // Clutches are inputs (written by `input`); the rest are notes for the reader.
        let (kind, detail) = match &m.kind {
            MarkerKind::StaleGap { gap_s } => ("stale", format!("gap of {gap_s} s")),
            MarkerKind::Refused { reason } => ("error", reason.clone()),
            MarkerKind::Degenerate { lane, .. } => ("degenerate", format!("lane {lane}")),
            _ => return,
        };
        if let Err(e) = self
            .rec
            .event(m.log_time_ns, m.log_time_ns as i64, kind, &detail)
        {
            self.error = Some(e);
        }
    }
}
