//! `iom-viz map`'s throughput, file in → file out, on a generated input of realistic
//! lines: today's line-by-line path with `Vec<f64>` parsing (kept here as the baseline)
//! against `map_stream` and `map_parallel` at 1 and 2 threads, in turns, in the same run.
//!
//! `cargo bench --bench map_stream` (release). `MAP_BENCH_LINES` sets the line count
//! (default 1,000,000), `MAP_BENCH_ROUNDS` the rounds (default 3), `MAP_BENCH_METHOD` the
//! method (default iom). The input stays at `target/map_stream/cases.jsonl` for timing the
//! binary itself (`MAP_BENCH_ROUNDS=0` only writes it). Every output is checked to be the
//! baseline's bytes.

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Read, Write};
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::time::Instant;

use iom_viz::cli::jsonl::{
    CaseJson, ErrorJson, MAX_LINE_BYTES, Pipeline, ResultJson, map_parallel, map_stream,
};
use iom_viz::geometry::{FopOptions, Method, mapping::map};
use serde::Serialize;

/// splitmix64: a fixed, dependency-free stream of numbers for the input.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    /// A uniformly random unit quaternion (Shoemake).
    fn quat(&mut self) -> [f64; 4] {
        let (u1, u2, u3) = (self.unit(), self.unit(), self.unit());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let tau = std::f64::consts::TAU;
        [
            b * (tau * u3).cos(),
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
        ]
    }
}

#[derive(Serialize)]
struct Case {
    r_m: [f64; 4],
    r_s: [f64; 4],
    kappa: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    p_m: Option<[f64; 3]>,
}

/// Lines as a teleoperation logger writes them: poses at full precision (serde_json's
/// shortest floats), κ a unit axis, a position on half of them; one line in 1,000 bad.
fn generate(path: &Path, lines: usize) -> io::Result<u64> {
    let mut rng = Rng(0x5eed_1e55);
    let mut w = BufWriter::new(File::create(path)?);
    let mut bytes = 0u64;
    let mut line = Vec::with_capacity(512);
    for i in 0..lines {
        line.clear();
        if i % 1000 == 999 {
            line.extend_from_slice(br#"{"r_m":[1,0,0,0],"r_s":[0,0,0,0],"kappa":[0,0,1]}"#);
        } else {
            let r_m = rng.quat();
            let mut r_s = rng.quat();
            // Slaves near their masters, as in use.
            for (s, m) in r_s.iter_mut().zip(r_m) {
                *s = m + 0.2 * (*s - m);
            }
            let n = r_s.iter().map(|x| x * x).sum::<f64>().sqrt();
            r_s.iter_mut().for_each(|x| *x /= n);
            let k = rng.quat();
            let kn = (k[1] * k[1] + k[2] * k[2] + k[3] * k[3]).sqrt();
            let case = Case {
                r_m,
                r_s,
                kappa: [k[1] / kn, k[2] / kn, k[3] / kn],
                p_m: (rng.unit() < 0.5).then(|| {
                    [
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                        rng.range(0.0, 2.0),
                    ]
                }),
            };
            serde_json::to_writer(&mut line, &case).map_err(io::Error::other)?;
        }
        line.push(b'\n');
        bytes += line.len() as u64;
        w.write_all(&line)?;
    }
    w.flush()?;
    Ok(bytes)
}

/// `iom-viz map` as it was before the pipeline: one line at a time, the case parsed
/// into `Vec<f64>` fields ([`CaseJson`]), written through a `BufWriter`. The baseline.
fn legacy_map_stream<R: BufRead, W: Write>(
    method: Method,
    opts: &FopOptions,
    mut input: R,
    mut output: W,
) -> io::Result<u64> {
    let mut lines = 0u64;
    let mut buf = Vec::with_capacity(256);
    let mut out = Vec::with_capacity(256);
    loop {
        buf.clear();
        let mut too_long = false;
        let mut any = false;
        loop {
            let chunk = input.fill_buf()?;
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
            input.consume(take);
            if done {
                break;
            }
        }
        if !any {
            break;
        }
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        lines += 1;
        let res = if too_long {
            Err(format!("line longer than {MAX_LINE_BYTES} bytes"))
        } else {
            match std::str::from_utf8(&buf) {
                Ok(s) if s.trim().is_empty() => Err("empty line".to_string()),
                Ok(s) => serde_json::from_str::<CaseJson>(s)
                    .map_err(|e| format!("invalid JSON case: {e}"))
                    .and_then(|c| c.to_input().map_err(|e| e.to_string()))
                    .map(|i| ResultJson::from(&map(method, &i, opts, None))),
                Err(e) => Err(format!("line is not UTF-8: {e}")),
            }
        };
        out.clear();
        match res {
            Ok(r) => serde_json::to_writer(&mut out, &r),
            Err(error) => serde_json::to_writer(&mut out, &ErrorJson { line: lines, error }),
        }
        .map_err(io::Error::other)?;
        out.push(b'\n');
        output.write_all(&out)?;
    }
    output.flush()?;
    Ok(lines)
}

#[derive(Clone, Copy)]
enum Path_ {
    Legacy,
    Stream,
    Parallel(usize),
}

impl Path_ {
    fn name(self) -> String {
        match self {
            Path_::Legacy => "legacy line-by-line (baseline)".into(),
            Path_::Stream => "map_stream (1 thread, line by line)".into(),
            Path_::Parallel(n) => format!("map_parallel --threads {n}"),
        }
    }

    /// Map `input` into `output`, both files; seconds taken and lines.
    fn run(self, method: Method, input: &Path, output: &Path) -> io::Result<(f64, u64)> {
        let opts = FopOptions::default();
        let t = Instant::now();
        let inp = File::open(input)?;
        let out = BufWriter::new(File::create(output)?);
        let lines = match self {
            Path_::Legacy => legacy_map_stream(method, &opts, BufReader::new(inp), out)?,
            Path_::Stream => map_stream(method, &opts, BufReader::new(inp), out)?.lines,
            Path_::Parallel(n) => {
                let cfg = Pipeline::with_threads(NonZeroUsize::new(n).expect("n ≥ 1"));
                map_parallel(method, &opts, inp, out, &cfg)?.lines
            }
        };
        Ok((t.elapsed().as_secs_f64(), lines))
    }
}

fn same_bytes(a: &Path, b: &Path) -> io::Result<bool> {
    let (mut a, mut b) = (
        BufReader::new(File::open(a)?),
        BufReader::new(File::open(b)?),
    );
    let (mut x, mut y) = (vec![0u8; 1 << 16], vec![0u8; 1 << 16]);
    loop {
        let n = a.read(&mut x)?;
        if n == 0 {
            return Ok(b.read(&mut y)? == 0);
        }
        b.read_exact(&mut y[..n])?;
        if x[..n] != y[..n] {
            return Ok(false);
        }
    }
}

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() -> io::Result<()> {
    let lines: usize = env("MAP_BENCH_LINES", 1_000_000);
    let rounds: usize = env("MAP_BENCH_ROUNDS", 3);
    let method: Method = std::env::var("MAP_BENCH_METHOD")
        .unwrap_or_else(|_| "iom".into())
        .parse()
        .map_err(|e| io::Error::other(format!("{e}")))?;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/map_stream");
    std::fs::create_dir_all(&dir)?;
    let input = dir.join("cases.jsonl");
    let bytes = generate(&input, lines)?;
    println!(
        "input: {lines} lines, {:.1} MB, method {method}, {rounds} rounds",
        bytes as f64 / 1e6
    );
    if rounds == 0 {
        println!("input left at {}", input.display());
        return Ok(());
    }
    let paths = [
        Path_::Legacy,
        Path_::Stream,
        Path_::Parallel(1),
        Path_::Parallel(2),
    ];
    // rates[path][round], lines/s
    let mut rates = vec![Vec::new(); paths.len()];
    for _ in 0..rounds {
        for (i, p) in paths.iter().enumerate() {
            let out = dir.join(format!("out-{i}.jsonl"));
            let (secs, n) = p.run(method, &input, &out)?;
            assert_eq!(n, lines as u64, "{}", p.name());
            rates[i].push(n as f64 / secs);
        }
        for (i, p) in paths.iter().enumerate().skip(1) {
            let same = same_bytes(
                &dir.join("out-0.jsonl"),
                &dir.join(format!("out-{i}.jsonl")),
            )?;
            assert!(same, "{} differs from the baseline", p.name());
        }
    }
    println!(
        "| path | lines/s (min · median · max) | × baseline (min · median · max, per round) |"
    );
    println!("|---|---:|---:|");
    for (i, p) in paths.iter().enumerate() {
        let mut r = rates[i].clone();
        let mut ratio: Vec<f64> = rates[i].iter().zip(&rates[0]).map(|(a, b)| a / b).collect();
        r.sort_by(f64::total_cmp);
        ratio.sort_by(f64::total_cmp);
        let mid = |v: &[f64]| v[v.len() / 2];
        println!(
            "| {} | {:.0} · {:.0} · {:.0} | {:.2} · {:.2} · {:.2} |",
            p.name(),
            r[0],
            mid(&r),
            r[r.len() - 1],
            ratio[0],
            mid(&ratio),
            ratio[ratio.len() - 1]
        );
    }
    for i in 0..paths.len() {
        std::fs::remove_file(dir.join(format!("out-{i}.jsonl")))?;
    }
    Ok(())
}
