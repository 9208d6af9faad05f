//! `iom-viz map`'s chunked, multi-threaded pipeline (`map_parallel`) and its line-by-line
//! path (`map_stream`) against a reference written here from the format's definition: the
//! input split at `\n`, each line checked (length, CR, UTF-8, empty), parsed by serde_json
//! into `Vec<f64>` fields, validated, mapped by `mapping::map` and written by
//! `serde_json::to_writer`. The output must be the same bytes, for every thread count and
//! for chunk sizes that cut the input at and next to line boundaries.
#![cfg(feature = "cli")]

mod fuzz_support;

use std::io::{self, Read, Write};
use std::num::NonZeroUsize;

use fuzz_support::Rng;
use iom_viz::cli::jsonl::{MAX_LINE_BYTES, Pipeline, Summary, map_parallel, map_stream};
use iom_viz::geometry::{
    FopOptions, GeometryError, MapInput, Method,
    mapping::map,
    so3::{axis_from, rot_from_wxyz, rot_to_wxyz, vec_from},
};
use proptest::prelude::*;
use serde::{Deserialize, Serialize};

// ---- The reference -------------------------------------------------------------------

/// A case as the format defines it. The name is the one error messages show.
#[derive(Deserialize)]
struct CaseJson {
    r_m: Vec<f64>,
    r_s: Vec<f64>,
    kappa: Vec<f64>,
    #[serde(default)]
    p_m: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct Mapped {
    r_sd: [f64; 4],
    p_sd: [f64; 3],
    theta_min: Option<f64>,
    distance: f64,
    degenerate: bool,
}

#[derive(Serialize)]
struct Failed<'a> {
    line: u64,
    error: &'a str,
}

fn exact<const N: usize>(what: &'static str, v: &[f64]) -> Result<[f64; N], GeometryError> {
    <[f64; N]>::try_from(v).map_err(|_| GeometryError::WrongLength {
        what,
        expected: N,
        got: v.len(),
    })
}

fn reference_line(method: Method, line: &[u8]) -> Result<Mapped, String> {
    if line.len() > MAX_LINE_BYTES {
        return Err(format!("line longer than {MAX_LINE_BYTES} bytes"));
    }
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let text = std::str::from_utf8(line).map_err(|e| format!("line is not UTF-8: {e}"))?;
    if text.trim().is_empty() {
        return Err("empty line".into());
    }
    let c: CaseJson = serde_json::from_str(text).map_err(|e| format!("invalid JSON case: {e}"))?;
    let input = (|| {
        Ok::<_, GeometryError>(MapInput {
            r_m: rot_from_wxyz("r_m", exact("r_m", &c.r_m)?)?,
            r_s: rot_from_wxyz("r_s", exact("r_s", &c.r_s)?)?,
            kappa: axis_from("kappa", exact("kappa", &c.kappa)?)?,
            p_m: match &c.p_m {
                Some(p) => vec_from("p_m", exact("p_m", p)?)?,
                None => nalgebra::Vector3::zeros(),
            },
        })
    })()
    .map_err(|e| e.to_string())?;
    let out = map(method, &input, &FopOptions::default(), None);
    Ok(Mapped {
        r_sd: rot_to_wxyz(&out.r_sd),
        p_sd: [out.p_sd.x, out.p_sd.y, out.p_sd.z],
        theta_min: out.theta_min,
        distance: out.distance,
        degenerate: out.degenerate(),
    })
}

/// The output of a whole input and its counts.
fn reference(method: Method, input: &[u8]) -> (Vec<u8>, Summary) {
    let mut pieces: Vec<&[u8]> = input.split(|&b| b == b'\n').collect();
    // The piece after a final '\n' (or of an empty input) is no line.
    if pieces.last().is_some_and(|p| p.is_empty()) {
        pieces.pop();
    }
    let mut out = Vec::new();
    let mut s = Summary::default();
    for (i, line) in pieces.iter().enumerate() {
        s.lines += 1;
        match reference_line(method, line) {
            Ok(m) => serde_json::to_writer(&mut out, &m).unwrap(),
            Err(e) => {
                s.failed += 1;
                serde_json::to_writer(
                    &mut out,
                    &Failed {
                        line: i as u64 + 1,
                        error: &e,
                    },
                )
                .unwrap();
            }
        }
        out.push(b'\n');
    }
    (out, s)
}

// ---- Inputs --------------------------------------------------------------------------

/// A reader that hands out at most a varying few bytes per call, so that line ends fall
/// anywhere in the reader's buffer; it can fail after a given number of bytes.
struct Trickle<'a> {
    data: &'a [u8],
    pos: usize,
    rng: Rng,
    max_read: usize,
    fail_at: Option<usize>,
}

impl<'a> Trickle<'a> {
    fn new(data: &'a [u8], seed: u64, max_read: usize) -> Self {
        Trickle {
            data,
            pos: 0,
            rng: Rng::new(seed),
            max_read,
            fail_at: None,
        }
    }
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let end = self.fail_at.unwrap_or(self.data.len()).min(self.data.len());
        if self.pos >= end && self.fail_at.is_some() {
            return Err(io::Error::other("disk on fire"));
        }
        let n = (1 + self.rng.below(self.max_read))
            .min(buf.len())
            .min(end - self.pos);
        buf[..n].copy_from_slice(&self.data[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// A writer that fails once it has taken `limit` bytes.
struct Full {
    taken: usize,
    limit: usize,
}

impl Write for Full {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.taken + buf.len() > self.limit {
            return Err(io::Error::new(io::ErrorKind::StorageFull, "full"));
        }
        self.taken += buf.len();
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn num(rng: &mut Rng, x: f64) -> String {
    // Each way JSON spells a number: shortest, exponent, integer, many digits.
    match rng.below(6) {
        0 => format!("{x:e}"),
        1 => format!("{x:.25}"),
        2 if x == x.trunc() && x.abs() < 1e15 => format!("{}", x as i64),
        3 => format!("{:E}", x),
        _ => format!("{x}"),
    }
}

/// An array as compact writers give it (`plain`: serde_json's shortest numbers, no
/// spaces), or with mixed spellings and sometimes spaces.
fn arr(rng: &mut Rng, v: &[f64], plain: bool) -> String {
    let parts: Vec<String> = v
        .iter()
        .map(|&x| {
            if plain {
                serde_json::to_string(&x).unwrap()
            } else {
                num(rng, x)
            }
        })
        .collect();
    let sep = if !plain && rng.chance(0.1) {
        " , "
    } else {
        ","
    };
    format!("[{}]", parts.join(sep))
}

fn good(rng: &mut Rng) -> String {
    let r_m = rng.unit_quat();
    let r_s = if rng.chance(0.1) {
        let [w, x, y, z] = r_m;
        [-x, w, -z, y]
    } else {
        rng.unit_quat()
    };
    let kappa = [rng.number(), rng.number(), rng.number()];
    // Half of the lines in the shape that `iom-viz map` reads without serde_json.
    let plain = rng.chance(0.5);
    let mut s = format!(
        r#"{{"r_m":{},"r_s":{},"kappa":{}"#,
        arr(rng, &r_m, plain),
        arr(rng, &r_s, plain),
        arr(rng, &kappa, plain)
    );
    if rng.chance(0.5) {
        let p = [rng.number(), rng.number(), rng.number()];
        s += &format!(r#","p_m":{}"#, arr(rng, &p, plain));
    }
    if !plain && rng.chance(0.05) {
        s += r#","note":{"any":[1,"x",null]}"#;
    }
    s.push('}');
    s
}

/// Every kind of refused line the format knows.
const BAD: &[&str] = &[
    "{not json",
    "not json",
    "[]",
    "null",
    "42",
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0]}"#,
    r#"{"r_m":[0,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,0]}"#,
    r#"{"r_m":[1,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0,0,"x"]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0],"p_m":[1,2]}"#,
    r#"{"r_m":[2,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":["a",0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0],"p_m":[1e999,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0],"p_m":"here"}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":{"x":1}}"#,
    r#"{"r_m":[1,0,0,0],"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]} trailing"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0],}"#,
    r#"{"r_m":[1,0,0,0,],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,-]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,01]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,true]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,"\u0000\n\"\\"]}"#,
    r#"[[1,0,0,0],[1,0,0,0]]"#,
    r#"[[1,0,0,0],[1,0,0,0],[0,0,1],[1,2,3],5]"#,
    r#"{"r_m":[NaN,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
    "   ",
    "\t",
    "",
    "\r",
];

/// Refused or unusual lines that are only valid as a whole or that stress the reader.
const ODD_GOOD: &[&str] = &[
    r#"[[1,0,0,0],[1,0,0,0],[0,0,1]]"#,
    r#"[[1,0,0,0],[1,0,0,0],[0,0,1],[1,2,3]]"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0],"p_m":null}"#,
    r#"  {"kappa":[1e-320,0,0],"r_s":[1,0,0,0],"r_m":[1.0,0.0,-0.0,0.0]}  "#,
    r#"{"r_m":[0.99999999999,0,0,0],"r_s":[1,0,0,0],"kappa":[12345678901234567890123,0,0]}"#,
    r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0.000000000000000000000000000001e-280,1,0]}"#,
];

fn bad_bytes(rng: &mut Rng) -> Vec<u8> {
    match rng.below(4) {
        0 => b"{\"r_m\":[1,0,0,0],\"r_s\":[1,0,0,0],\"kappa\":[1,0,0],\"x\":\"\xff\"}".to_vec(),
        1 => vec![0xc3],
        2 => b"\xe2\x82 broken".to_vec(),
        _ => b"{\"r_m\":\"\xed\xa0\x80\"}".to_vec(),
    }
}

/// A long line just under, at or over [`MAX_LINE_BYTES`] (a CR counts), or a long valid
/// one (whitespace inside the JSON).
fn long_line(rng: &mut Rng) -> Vec<u8> {
    let total = match rng.below(6) {
        0 => MAX_LINE_BYTES - 1,
        1 | 5 => MAX_LINE_BYTES,
        2 => MAX_LINE_BYTES + 1,
        3 => MAX_LINE_BYTES + 1 + rng.below(3 * MAX_LINE_BYTES),
        _ => 1000 + rng.below(100_000),
    };
    padded_case(total, rng.chance(0.3))
}

/// A valid case padded with spaces to `total` bytes, the last one a CR if `cr`.
fn padded_case(total: usize, cr: bool) -> Vec<u8> {
    let case = br#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#;
    let pad = total - case.len() - usize::from(cr);
    let mut v = case[..case.len() - 1].to_vec();
    v.extend(std::iter::repeat_n(b' ', pad));
    v.push(b'}');
    if cr {
        v.push(b'\r');
    }
    assert_eq!(v.len(), total);
    v
}

/// A corpus of `n` lines: good ones of every number spelling, every kind of bad line,
/// CRLF, non-UTF-8, long lines, and `fuzz_support`'s mutated cases.
fn corpus(seed: u64, n: usize, long_lines: bool) -> Vec<u8> {
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    for _ in 0..n {
        let line: Vec<u8> = match rng.below(1000) {
            0..600 => good(&mut rng).into_bytes(),
            600..820 => rng.pick(BAD).as_bytes().to_vec(),
            820..870 => rng.pick(ODD_GOOD).as_bytes().to_vec(),
            870..900 => bad_bytes(&mut rng),
            900..901 if long_lines => long_line(&mut rng),
            _ => fuzz_support::jsonl::line(&mut rng).into_bytes(),
        };
        out.extend_from_slice(&line);
        match rng.below(10) {
            0 => out.extend_from_slice(b"\r\n"),
            1 => out.extend_from_slice(b"\r\r\n"),
            _ => out.push(b'\n'),
        }
    }
    if rng.chance(0.5) {
        // No final newline.
        out.pop();
        if out.last() == Some(&b'\r') {
            out.pop();
        }
    }
    out
}

fn pipeline(threads: usize, chunk_bytes: usize, chunk_lines: usize) -> Pipeline {
    Pipeline {
        threads: NonZeroUsize::new(threads).unwrap(),
        chunk_bytes,
        chunk_lines,
    }
}

fn run_parallel(method: Method, input: impl Read + Send, cfg: &Pipeline) -> (Vec<u8>, Summary) {
    let mut out = Vec::new();
    let s = map_parallel(method, &FopOptions::default(), input, &mut out, cfg).unwrap();
    (out, s)
}

/// The first differing output line, for a readable failure.
fn first_difference(a: &[u8], b: &[u8]) -> String {
    let (la, lb): (Vec<_>, Vec<_>) = (
        a.split(|&c| c == b'\n').collect(),
        b.split(|&c| c == b'\n').collect(),
    );
    for (i, (x, y)) in la.iter().zip(&lb).enumerate() {
        if x != y {
            return format!(
                "output line {}:\n  got  {}\n  want {}",
                i + 1,
                String::from_utf8_lossy(&x[..x.len().min(400)]),
                String::from_utf8_lossy(&y[..y.len().min(400)])
            );
        }
    }
    format!("{} lines against {}", la.len(), lb.len())
}

fn assert_same(got: &(Vec<u8>, Summary), want: &(Vec<u8>, Summary), what: &str) {
    assert!(
        got.0 == want.0,
        "{what}: {}",
        first_difference(&got.0, &want.0)
    );
    assert_eq!(got.1, want.1, "{what}");
}

// ---- Tests ---------------------------------------------------------------------------

/// 20,000 lines with a few dozen long ones, through the pipeline at 1, 2 and 3 threads
/// and chunk sizes from one line to many, and through `map_stream`: all equal to the
/// reference.
#[test]
fn pipeline_equals_the_reference_on_a_mixed_corpus() {
    let input = corpus(0x9e37, 20_000, true);
    let method = Method::Iom;
    let want = reference(method, &input);
    // Some mutated lines hold a newline of their own.
    assert!(want.1.lines >= 20_000, "{:?}", want.1);
    assert!(
        want.1.failed > 20_000 / 5 && want.1.failed < 20_000 * 3 / 5,
        "{:?}",
        want.1
    );
    let got = {
        let mut out = Vec::new();
        let s = map_stream(method, &FopOptions::default(), &input[..], &mut out).unwrap();
        (out, s)
    };
    assert_same(&got, &want, "map_stream");
    for threads in [1, 2, 3] {
        for (bytes, lines) in [
            (1, 4096),
            (4096, 4096),
            (300, 2),
            (1 << 18, 4096),
            (1 << 20, 7),
        ] {
            let cfg = pipeline(threads, bytes, lines);
            let got = run_parallel(method, &input[..], &cfg);
            assert_same(&got, &want, &format!("{cfg:?}"));
        }
    }
}

/// Reads of 1 to a few hundred bytes put line ends at every position of the reader's
/// buffer (and cut chunks whenever it runs dry); every method.
#[test]
fn pipeline_equals_the_reference_with_short_reads() {
    let input = corpus(0x51ce, 3_000, false);
    for (i, method) in Method::ALL.into_iter().enumerate() {
        let want = reference(method, &input);
        for threads in [1, 2, 3] {
            let max_read = [1, 17, 300][threads - 1];
            let cfg = pipeline(threads, 64 + 97 * i, 1 + 5 * i);
            let got = run_parallel(method, Trickle::new(&input, i as u64, max_read), &cfg);
            assert_same(&got, &want, &format!("{method} {cfg:?} reads ≤ {max_read}"));
        }
    }
}

/// A read error ends the run with the error, after the output of every whole line read
/// before it, as `map_stream` does.
#[test]
fn read_error_keeps_the_lines_before_it() {
    let input = corpus(0xfa11, 400, false);
    let opts = FopOptions::default();
    let mut rng = Rng::new(7);
    for _ in 0..12 {
        let fail_at = rng.below(input.len());
        let mut want = Vec::new();
        let mut slow = Trickle::new(&input, 1, 64);
        slow.fail_at = Some(fail_at);
        let e = map_stream(Method::Dmm, &opts, io::BufReader::new(slow), &mut want).unwrap_err();
        assert_eq!(e.to_string(), "disk on fire");
        // The whole lines before the failing read, as the reference maps them.
        let whole = &input[..input[..fail_at]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1)];
        let reference_prefix = reference(Method::Dmm, whole).0;
        for threads in [1, 2, 3] {
            let mut t = Trickle::new(&input, 1, 64);
            t.fail_at = Some(fail_at);
            let mut got = Vec::new();
            let e = map_parallel(Method::Dmm, &opts, t, &mut got, &pipeline(threads, 200, 3))
                .unwrap_err();
            assert_eq!(e.to_string(), "disk on fire");
            assert!(
                got == reference_prefix,
                "threads {threads}, fail at {fail_at}: {}",
                first_difference(&got, &reference_prefix)
            );
        }
        // map_stream may have consumed (and mapped) less of the failing read's lines only
        // if its buffer ended earlier; with reads ending at `fail_at` both see the same.
        assert!(
            want == reference_prefix,
            "{}",
            first_difference(&want, &reference_prefix)
        );
    }
}

/// A write error stops the run and is returned, at any thread count, without a hang.
#[test]
fn write_error_is_returned() {
    let input = corpus(0xd15c, 5_000, false);
    for threads in [1, 2, 3] {
        for limit in [0, 1, 10_000, 200_000] {
            let mut w = Full { taken: 0, limit };
            let e = map_parallel(
                Method::Iom,
                &FopOptions::default(),
                &input[..],
                &mut w,
                &pipeline(threads, 1000, 50),
            )
            .unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::StorageFull, "threads {threads}");
        }
    }
}

/// Edge inputs: empty, only newlines, only CRs, no final newline, a lone too-long line.
#[test]
fn edge_inputs() {
    let case = r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#;
    let long = vec![b'x'; MAX_LINE_BYTES + 1];
    let inputs: Vec<Vec<u8>> = vec![
        vec![],
        b"\n".to_vec(),
        b"\n\n\n".to_vec(),
        b"\r".to_vec(),
        b"\r\n\r\n".to_vec(),
        case.as_bytes().to_vec(),
        format!("{case}\r").into_bytes(),
        format!("{case}\n{case}").into_bytes(),
        long.clone(),
        [&long[..], b"\n"].concat(),
        [&long[..], b"\r\n", case.as_bytes()].concat(),
        // At the limit (a CR counts, the LF does not): kept, kept, too long, too long.
        [&padded_case(MAX_LINE_BYTES, false)[..], b"\n"].concat(),
        [&padded_case(MAX_LINE_BYTES - 1, false)[..], b"\r\n"].concat(),
        [&padded_case(MAX_LINE_BYTES, true)[..], b"\n"].concat(),
        [
            &padded_case(MAX_LINE_BYTES + 1, false)[..],
            b"\n",
            case.as_bytes(),
        ]
        .concat(),
    ];
    for input in &inputs {
        let want = reference(Method::Iom, input);
        for threads in [1, 2, 3] {
            for bytes in [1, 1 << 18] {
                let got = run_parallel(Method::Iom, &input[..], &pipeline(threads, bytes, 4096));
                assert_same(
                    &got,
                    &want,
                    &format!(
                        "{threads} threads, input {:?}",
                        String::from_utf8_lossy(&input[..input.len().min(80)])
                    ),
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any interleaving of line fragments (good and bad cases, CR, LF, invalid bytes),
    /// any thread count and chunk size: the reference's bytes.
    #[test]
    fn any_stream_any_split(
        pieces in prop::collection::vec(0usize..12, 0..120),
        seed in any::<u64>(),
        threads in 1usize..4,
        chunk_bytes in 1usize..600,
        chunk_lines in 1usize..9,
        max_read in 1usize..200,
    ) {
        let mut rng = Rng::new(seed);
        let mut input = Vec::new();
        for p in pieces {
            match p {
                0..=3 => input.extend_from_slice(good(&mut rng).as_bytes()),
                4 => input.extend_from_slice(rng.pick(BAD).as_bytes()),
                5 => input.extend_from_slice(rng.pick(ODD_GOOD).as_bytes()),
                6 => input.extend_from_slice(&bad_bytes(&mut rng)),
                7 => input.push(b'\r'),
                8 => input.push(b' '),
                _ => input.push(b'\n'),
            }
        }
        let method = *rng.pick(&Method::ALL);
        let want = reference(method, &input);
        let got = run_parallel(
            method,
            Trickle::new(&input, seed, max_read),
            &pipeline(threads, chunk_bytes, chunk_lines),
        );
        prop_assert!(got == want, "{}", first_difference(&got.0, &want.0));
    }
}
