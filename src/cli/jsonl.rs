//! The JSON Lines format of `iom-viz map`: one mapping case per input line, one result (or
//! error) per output line, in order, in constant memory.

use std::io::{self, BufRead, Write};

use serde::{Deserialize, Serialize};

use crate::geometry::{
    FopOptions, GeometryError, MapInput, MapOutput, Method,
    mapping::map,
    so3::{axis_from, rot_from_wxyz, rot_to_wxyz, vec_from},
};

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

impl CaseJson {
    /// Validate into a mapping case.
    pub fn to_input(&self) -> Result<MapInput, GeometryError> {
        Ok(MapInput {
            r_m: rot_from_wxyz("r_m", arr("r_m", &self.r_m)?)?,
            r_s: rot_from_wxyz("r_s", arr("r_s", &self.r_s)?)?,
            kappa: axis_from("kappa", arr("kappa", &self.kappa)?)?,
            p_m: match &self.p_m {
                Some(p) => vec_from("p_m", arr("p_m", p)?)?,
                None => nalgebra::Vector3::zeros(),
            },
        })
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
pub fn map_line(method: Method, opts: &FopOptions, line: &str) -> Result<ResultJson, String> {
    if line.trim().is_empty() {
        return Err("empty line".into());
    }
    let case: CaseJson =
        serde_json::from_str(line).map_err(|e| format!("invalid JSON case: {e}"))?;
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

enum Line {
    Text,
    TooLong,
    Eof,
}

/// Read one line into `buf` (without the newline), refusing to hold more than
/// [`MAX_LINE_BYTES`]: an over-long line is consumed and dropped.
fn read_line_bounded<R: BufRead>(reader: &mut R, buf: &mut Vec<u8>) -> io::Result<Line> {
    buf.clear();
    let mut too_long = false;
    let mut any = false;
    loop {
        let chunk = reader.fill_buf()?;
        if chunk.is_empty() {
            break;
        }
        any = true;
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        let body = if done {
            &chunk[..take - 1]
        } else {
            &chunk[..take]
        };
        if !too_long {
            if buf.len() + body.len() > MAX_LINE_BYTES {
                too_long = true;
                buf.clear();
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
    if buf.last() == Some(&b'\r') {
        buf.pop();
    }
    Ok(Line::Text)
}

/// Map a whole JSON Lines stream, writing one line per input line.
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
        let res = match read_line_bounded(&mut input, &mut buf)? {
            Line::Eof => break,
            Line::TooLong => Err(format!("line longer than {MAX_LINE_BYTES} bytes")),
            Line::Text => match std::str::from_utf8(&buf) {
                Ok(s) => map_line(method, opts, s),
                Err(e) => Err(format!("line is not UTF-8: {e}")),
            },
        };
        summary.lines += 1;
        out.clear();
        match res {
            Ok(r) => serde_json::to_writer(&mut out, &r),
            Err(error) => {
                summary.failed += 1;
                serde_json::to_writer(
                    &mut out,
                    &ErrorJson {
                        line: summary.lines,
                        error,
                    },
                )
            }
        }
        .map_err(io::Error::other)?;
        out.push(b'\n');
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
