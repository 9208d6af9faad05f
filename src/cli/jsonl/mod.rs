//! The JSON Lines format of `iom-viz map`: one mapping case per input line, one result (or
//! error) per output line, in order, in constant memory.
//!
//! [`map_stream`] maps line by line on the calling thread; [`map_parallel`] cuts the input
//! into chunks of whole lines, maps them on worker threads and writes them back in input
//! order. Both read lines by the same rule ([`MAX_LINE_BYTES`], CRLF, a last line without
//! newline) and map a line by the same code, so their output is the same to the byte.

use std::io::{self, BufRead, Write};

use serde::{Deserialize, Serialize};

use crate::geometry::{
    FopOptions, GeometryError, MapInput, MapOutput, Method,
    mapping::map,
    so3::{axis_from, rot_from_wxyz, rot_to_wxyz, vec_from},
};

mod case;
mod pipeline;

pub use pipeline::{Pipeline, map_parallel};

/// Longest accepted input line, in bytes; longer lines are skipped (with an error line)
/// without being held in memory.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// One input case as it appears on a line. Unknown fields are ignored.
#[derive(Debug, Clone, Deserialize)]
pub struct CaseJson {
    /// Master orientation, Hamilton `[w, x, y, z]`.
    pub r_m: Vec<f64>,
    /// Slave orientation, Hamilton `[w, x, y, z]`.
    pub r_s: Vec<f64>,
    /// Missing DoF κ `[x, y, z]` in R_m's frame; any non-zero length.
    pub kappa: Vec<f64>,
    /// Master position `[x, y, z]`; zero when absent.
    #[serde(default)]
    pub p_m: Option<Vec<f64>>,
}

/// One output line.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ResultJson {
    /// Desired slave orientation `[w, x, y, z]` with w ≥ 0.
    pub r_sd: [f64; 4],
    /// Desired slave position.
    pub p_sd: [f64; 3],
    /// θ_min (null for EPDM, 0 for DMM).
    pub theta_min: Option<f64>,
    /// d∠(R_s, R_sd).
    pub distance: f64,
    /// Whether the FOP was degenerate.
    pub degenerate: bool,
}

/// An error line.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ErrorJson {
    /// 1-based input line number.
    pub line: u64,
    /// What was wrong.
    pub error: String,
}

fn arr<const N: usize>(what: &'static str, values: &[f64]) -> Result<[f64; N], GeometryError> {
    values.try_into().map_err(|_| GeometryError::WrongLength {
        what,
        expected: N,
        got: values.len(),
    })
}

/// The validation of a case behind both parsed forms, in one order (r_m, r_s, kappa, p_m;
/// each field's length before its values), so that a line with several faults reports
/// the same one whichever form read it.
fn validate(
    r_m: impl FnOnce() -> Result<[f64; 4], GeometryError>,
    r_s: impl FnOnce() -> Result<[f64; 4], GeometryError>,
    kappa: impl FnOnce() -> Result<[f64; 3], GeometryError>,
    p_m: Option<impl FnOnce() -> Result<[f64; 3], GeometryError>>,
) -> Result<MapInput, GeometryError> {
    Ok(MapInput {
        r_m: rot_from_wxyz("r_m", r_m()?)?,
        r_s: rot_from_wxyz("r_s", r_s()?)?,
        kappa: axis_from("kappa", kappa()?)?,
        p_m: match p_m {
            Some(p) => vec_from("p_m", p()?)?,
            None => nalgebra::Vector3::zeros(),
        },
    })
}

impl CaseJson {
    /// Validate into a mapping case.
    pub fn to_input(&self) -> Result<MapInput, GeometryError> {
        validate(
            || arr("r_m", &self.r_m),
            || arr("r_s", &self.r_s),
            || arr("kappa", &self.kappa),
            self.p_m.as_ref().map(|p| move || arr("p_m", p)),
        )
    }
}

impl case::CaseJson {
    fn to_input(&self) -> Result<MapInput, GeometryError> {
        validate(
            || self.r_m.get("r_m"),
            || self.r_s.get("r_s"),
            || self.kappa.get("kappa"),
            self.p_m.as_ref().map(|p| move || p.get("p_m")),
        )
    }
}

impl From<&MapOutput> for ResultJson {
    fn from(out: &MapOutput) -> Self {
        ResultJson {
            r_sd: rot_to_wxyz(&out.r_sd),
            p_sd: [out.p_sd.x, out.p_sd.y, out.p_sd.z],
            theta_min: out.theta_min,
            distance: out.distance,
            degenerate: out.degenerate(),
        }
    }
}

/// Parse and map one line. Errors are messages for the error line.
///
/// The line is parsed as [`CaseJson`] is, into arrays on the stack (no allocation unless
/// the line fails); a line in the compact shape that JSON writers give, with plain numbers,
/// is read directly, to the same values as serde_json's.
pub fn map_line(method: Method, opts: &FopOptions, line: &str) -> Result<ResultJson, String> {
    if line.trim().is_empty() {
        return Err("empty line".into());
    }
    let case: case::CaseJson = match case::compact(line.as_bytes()) {
        Some(c) => c,
        None => serde_json::from_str(line).map_err(|e| format!("invalid JSON case: {e}"))?,
    };
    let input = case.to_input().map_err(|e| e.to_string())?;
    // Each line is an independent case, so no previous θ carries over: in the degenerate
    // band a line gets the closed form's θ_min (flagged "degenerate"), 0 only at margin 0 (to one ulp of π).
    Ok(ResultJson::from(&map(method, &input, opts, None)))
}

/// Counts of a `map` run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Summary {
    /// Lines read.
    pub lines: u64,
    /// Lines that failed.
    pub failed: u64,
}

impl std::ops::AddAssign for Summary {
    fn add_assign(&mut self, other: Summary) {
        self.lines += other.lines;
        self.failed += other.failed;
    }
}

/// One input line as read.
pub(crate) enum Line {
    /// A line within the limit, appended to the buffer without its `\n` (or `\r\n`).
    Text,
    /// A line over the limit, consumed and dropped.
    TooLong,
    /// No more input.
    Eof,
}

/// Read one line and append it to `buf` (without the newline, and without a `\r` before
/// it), refusing to hold more than `max_bytes` of it ([`MAX_LINE_BYTES`] for `map`): an over-long line (its length
/// counts a `\r` but not the `\n`) is consumed and dropped, leaving `buf` as it was.
pub(crate) fn read_line_bounded<R: BufRead + ?Sized>(
    reader: &mut R,
    buf: &mut Vec<u8>,
    max_bytes: usize,
) -> io::Result<Line> {
    let start = buf.len();
    let mut too_long = false;
    let mut any = false;
    loop {
        let chunk = reader.fill_buf()?;
        if chunk.is_empty() {
            break;
        }
        any = true;
        let (take, done) = match memchr::memchr(b'\n', chunk) {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        let body = if done {
            &chunk[..take - 1]
        } else {
            &chunk[..take]
        };
        if !too_long {
            if buf.len() - start + body.len() > max_bytes {
                too_long = true;
                buf.truncate(start);
            } else {
                buf.extend_from_slice(body);
            }
        }
        reader.consume(take);
        if done {
            break;
        }
    }
    if !any {
        return Ok(Line::Eof);
    }
    if too_long {
        return Ok(Line::TooLong);
    }
    if buf.len() > start && buf.last() == Some(&b'\r') {
        buf.pop();
    }
    Ok(Line::Text)
}

/// A line as the mapper sees it: its bytes, or the fact that it was too long to keep.
#[derive(Debug, Clone, Copy)]
enum Raw<'a> {
    Text(&'a [u8]),
    TooLong,
}

/// Map input line `number` (1-based) and append its output line, newline included, to
/// `out`. Returns whether the line failed.
fn map_raw_into(
    method: Method,
    opts: &FopOptions,
    number: u64,
    raw: Raw<'_>,
    out: &mut Vec<u8>,
) -> io::Result<bool> {
    let res = match raw {
        Raw::TooLong => Err(format!("line longer than {MAX_LINE_BYTES} bytes")),
        Raw::Text(bytes) => match std::str::from_utf8(bytes) {
            Ok(s) => map_line(method, opts, s),
            Err(e) => Err(format!("line is not UTF-8: {e}")),
        },
    };
    let failed = res.is_err();
    match res {
        Ok(r) => serde_json::to_writer(&mut *out, &r),
        Err(error) => serde_json::to_writer(
            &mut *out,
            &ErrorJson {
                line: number,
                error,
            },
        ),
    }
    .map_err(io::Error::other)?;
    out.push(b'\n');
    Ok(failed)
}

/// Map a whole JSON Lines stream line by line on this thread, writing one line per input
/// line. [`map_parallel`] gives the same output, faster.
pub fn map_stream<R: BufRead, W: Write>(
    method: Method,
    opts: &FopOptions,
    mut input: R,
    mut output: W,
) -> io::Result<Summary> {
    let mut summary = Summary::default();
    let mut buf = Vec::with_capacity(256);
    let mut out = Vec::with_capacity(256);
    loop {
        buf.clear();
        let raw = match read_line_bounded(&mut input, &mut buf, MAX_LINE_BYTES)? {
            Line::Eof => break,
            Line::TooLong => Raw::TooLong,
            Line::Text => Raw::Text(&buf),
        };
        summary.lines += 1;
        out.clear();
        if map_raw_into(method, opts, summary.lines, raw, &mut out)? {
            summary.failed += 1;
        }
        output.write_all(&out)?;
    }
    output.flush()?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(text: &str) -> (String, Summary) {
        let mut out = Vec::new();
        let s = map_stream(
            Method::Iom,
            &FopOptions::default(),
            text.as_bytes(),
            &mut out,
        )
        .unwrap();
        (String::from_utf8(out).unwrap(), s)
    }

    #[test]
    fn good_and_bad_lines_keep_order() {
        let text = concat!(
            r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,2]}"#,
            "\n",
            "not json\n",
            "\n",
            r#"{"r_m":[0,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,1]}"#,
            "\n",
            r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,1],"p_m":[1,2,3],"extra":1}"#
        );
        let (out, s) = run(text);
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), 5);
        assert_eq!(
            s,
            Summary {
                lines: 5,
                failed: 3
            }
        );
        assert!(lines[1].contains("\"line\":2"));
        assert!(lines[2].contains("empty line"));
        assert!(lines[3].contains("zero quaternion"));
        let r: ResultJson = serde_json::from_str(lines[4]).unwrap();
        assert_eq!(r.p_sd, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn too_long_line_is_dropped_not_held() {
        let mut text = "x".repeat(MAX_LINE_BYTES + 10);
        text.push('\n');
        text.push_str(r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#);
        let (out, s) = run(&text);
        assert_eq!(s.failed, 1);
        assert_eq!(out.lines().count(), 2);
    }
}
