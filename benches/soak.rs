//! Soak of the node as a user runs it: `iom-viz serve` fed by `iom-viz master-sim` at 1 kHz
//! for a given time, with ten subscribers on `/iom/slave_pose_desired`: eight normal ones,
//! one that reads slowly on purpose (its queue overflows, it loses its oldest frames) and
//! one that reconnects every few seconds. Every interval it samples the node's resident
//! memory, the subscribers' latency (the master sample's header stamp, set by master-sim
//! at send time, to arrival) and the frames the normal subscribers missed, and prints a
//! table row. At the end the node is stopped with SIGTERM and must exit 0.
//!
//! ```sh
//! cargo bench --bench soak -- --duration-s 3600            # the docs' run (release)
//! cargo bench --profile dev --bench soak -- --duration-s 60 --check   # CI (debug build)
//! ```
//!
//! `--check` makes it a test: the node's RSS may grow by at most `--rss-growth-kb` (1024)
//! from the end of the warm-up (`--warmup-s`, 20 s) to the end, the normal subscribers may
//! miss no frame, each must have received frames in every interval, and the node must stop
//! cleanly. Latency is printed, never asserted (the machine is shared).
//!
//! Options: `--rate HZ` (1000), `--every-s S` (10), `--reconnect-s S` (3), `--slow-ms MS`
//! (5 per frame read), `--normal N` (8).

use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::Deserialize;
use tokio_tungstenite::tungstenite::stream::MaybeTlsStream;
use tokio_tungstenite::tungstenite::{self, Message, WebSocket};

const BIN: &str = env!("CARGO_BIN_EXE_iom-viz");
const TOPIC: &str = "/iom/slave_pose_desired";

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

struct Options {
    duration_s: f64,
    every_s: f64,
    warmup_s: f64,
    rate_hz: f64,
    reconnect_s: f64,
    slow_ms: u64,
    normal: usize,
    check: bool,
    rss_growth_kb: u64,
}

impl Options {
    fn parse() -> Result<Options, String> {
        let mut o = Options {
            duration_s: 60.0,
            every_s: 10.0,
            warmup_s: 20.0,
            rate_hz: 1000.0,
            reconnect_s: 3.0,
            slow_ms: 5,
            normal: 8,
            check: false,
            rss_growth_kb: 1024,
        };
        let mut args = std::env::args().skip(1);
        while let Some(a) = args.next() {
            let mut value = |name: &str| {
                args.next()
                    .ok_or_else(|| format!("{name} needs a value"))
                    .and_then(|v| v.parse::<f64>().map_err(|e| format!("{name} {v:?}: {e}")))
            };
            match a.as_str() {
                // cargo bench passes --bench to harness-less benchmarks.
                "--bench" => {}
                "--check" => o.check = true,
                "--duration-s" => o.duration_s = value(&a)?,
                "--every-s" => o.every_s = value(&a)?,
                "--warmup-s" => o.warmup_s = value(&a)?,
                "--rate" => o.rate_hz = value(&a)?,
                "--reconnect-s" => o.reconnect_s = value(&a)?,
                "--slow-ms" => o.slow_ms = value(&a)? as u64,
                "--normal" => o.normal = value(&a)? as usize,
                "--rss-growth-kb" => o.rss_growth_kb = value(&a)? as u64,
                other => return Err(format!("unknown option {other:?}")),
            }
        }
        if !(o.duration_s > o.warmup_s && o.every_s > 0.0 && o.rate_hz > 0.0) {
            return Err("need --duration-s > --warmup-s, --every-s > 0, --rate > 0".into());
        }
        Ok(o)
    }
}

#[derive(Deserialize)]
struct Frame {
    topic: String,
    msg: Msg,
}
#[derive(Deserialize)]
struct Msg {
    header: Hdr,
}
#[derive(Deserialize)]
struct Hdr {
    seq: u32,
    stamp: Stamp,
}
#[derive(Deserialize)]
struct Stamp {
    secs: u64,
    nsecs: u64,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// What one subscriber has seen, shared with the sampler.
#[derive(Default)]
struct SubStats {
    received: AtomicU64,
    /// Frames whose seq was skipped over (the stale rule's re-sends of a held seq are not
    /// frames missed, and are not counted as received either).
    missed: AtomicU64,
    reconnects: AtomicU64,
    /// Latency of the newest frame received, ns: for the slow subscriber, how far behind
    /// the stream it reads.
    last_latency_ns: AtomicU64,
    /// Latencies (ns) since the sampler last took them.
    latencies_ns: Mutex<Vec<u64>>,
}

fn connect(url: &str) -> Result<Ws, String> {
    let (mut ws, _) = tungstenite::connect(url).map_err(|e| format!("connect {url}: {e}"))?;
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_nodelay(true).map_err(|e| e.to_string())?;
        // A bounded read, so a subscriber notices the stop flag even when nothing arrives.
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .map_err(|e| e.to_string())?;
    }
    let sub = serde_json::json!({"op": "subscribe", "topic": TOPIC}).to_string();
    ws.send(Message::text(sub))
        .map_err(|e| format!("subscribe: {e}"))?;
    Ok(ws)
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Normal,
    /// Sleeps this long after every frame it reads.
    Slow(Duration),
    /// Closes and reconnects after this long.
    Reconnecting(Duration),
}

/// One subscriber's loop until `stop`.
fn subscribe(url: String, kind: Kind, stats: Arc<SubStats>, stop: Arc<AtomicBool>) {
    let mut ws = match connect(&url) {
        Ok(ws) => ws,
        Err(e) => {
            eprintln!("soak: subscriber: {e}");
            return;
        }
    };
    let mut last_seq: Option<u32> = None;
    let mut connected_at = Instant::now();
    while !stop.load(Relaxed) {
        if let Kind::Reconnecting(every) = kind
            && connected_at.elapsed() >= every
        {
            let _ = ws.close(None);
            let _ = ws.flush();
            match connect(&url) {
                Ok(n) => ws = n,
                Err(e) => {
                    eprintln!("soak: reconnecting subscriber: {e}");
                    return;
                }
            }
            stats.reconnects.fetch_add(1, Relaxed);
            // Frames sent while it was away are not missed frames of a connected client.
            last_seq = None;
            connected_at = Instant::now();
        }
        let text = match ws.read() {
            Ok(Message::Text(t)) => t,
            Ok(_) => continue,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => {
                if !stop.load(Relaxed) {
                    eprintln!("soak: subscriber read: {e}");
                }
                return;
            }
        };
        let arrived_ns = now_ns();
        let Ok(f) = serde_json::from_str::<Frame>(&text) else {
            continue;
        };
        if f.topic != TOPIC {
            continue;
        }
        let seq = f.msg.header.seq;
        match last_seq {
            // A held output re-sent by the stale rule, or an older frame: not new.
            Some(l) if seq <= l => continue,
            Some(l) => {
                stats.missed.fetch_add(u64::from(seq - l - 1), Relaxed);
            }
            None => {}
        }
        last_seq = Some(seq);
        stats.received.fetch_add(1, Relaxed);
        let sent_ns = f.msg.header.stamp.secs * 1_000_000_000 + f.msg.header.stamp.nsecs;
        let latency_ns = arrived_ns.saturating_sub(sent_ns);
        stats.last_latency_ns.store(latency_ns, Relaxed);
        if kind == Kind::Normal {
            stats.latencies_ns.lock().unwrap().push(latency_ns);
        }
        if let Kind::Slow(d) = kind {
            thread::sleep(d);
        }
    }
    let _ = ws.close(None);
    let _ = ws.flush();
}

/// The node's resident set, kB (Linux /proc).
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

fn percentile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// A child process that is killed if the soak ends early.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// The node's newest log lines (stderr), kept by a reader thread.
type Log = Arc<Mutex<VecDeque<String>>>;

fn start_serve() -> Result<(Proc, String, Log), String> {
    let mut child = Command::new(BIN)
        .args(["serve", "--bind", "127.0.0.1:0", "--stats-every", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("start {BIN} serve: {e}"))?;
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .map_err(|e| e.to_string())?;
    let url = line
        .trim()
        .strip_prefix("iom-viz serve: listening on ")
        .ok_or_else(|| format!("unexpected first line {line:?}"))?
        .to_string();
    // The node's log: its stats lines carry its own count of dropped frames.
    let log = Arc::new(Mutex::new(VecDeque::new()));
    let stderr = child.stderr.take().unwrap();
    let sink = log.clone();
    thread::spawn(move || {
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            let mut q = sink.lock().unwrap();
            q.push_back(l);
            if q.len() > 64 {
                q.pop_front();
            }
        }
    });
    Ok((Proc(child), url, log))
}

/// The node's total of dropped frames from its latest stats line.
fn node_dropped(log: &Mutex<VecDeque<String>>) -> Option<u64> {
    let q = log.lock().unwrap();
    q.iter().rev().find_map(|l| {
        let rest = l.split(", dropped ").nth(1)?;
        rest.split_whitespace().next()?.parse().ok()
    })
}

fn main() -> ExitCode {
    let o = match Options::parse() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("soak: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&o) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("soak: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(o: &Options) -> Result<bool, String> {
    let (mut serve, url, log) = start_serve()?;
    let pid = serve.0.id();
    let stop = Arc::new(AtomicBool::new(false));
    let kinds: Vec<Kind> = std::iter::repeat_n(Kind::Normal, o.normal)
        .chain([
            Kind::Slow(Duration::from_millis(o.slow_ms)),
            Kind::Reconnecting(Duration::from_secs_f64(o.reconnect_s)),
        ])
        .collect();
    let subs: Vec<(Kind, Arc<SubStats>)> = kinds
        .iter()
        .map(|&k| (k, Arc::new(SubStats::default())))
        .collect();
    let threads: Vec<_> = subs
        .iter()
        .map(|(k, s)| {
            let (url, k, s, stop) = (url.clone(), *k, s.clone(), stop.clone());
            thread::spawn(move || subscribe(url, k, s, stop))
        })
        .collect();
    // Give the subscriptions a moment to land before the stream starts; frames sent
    // before a subscriber's first are not counted as missed anyway.
    thread::sleep(Duration::from_millis(500));
    let mut sim = Proc(
        Command::new(BIN)
            .args([
                "master-sim",
                "--url",
                &url,
                "--rate",
                &o.rate_hz.to_string(),
                "--duration",
                &o.duration_s.to_string(),
                "--script",
                "smooth",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("start master-sim: {e}"))?,
    );
    println!(
        "soak: {} at {} Hz for {} s, {} normal + 1 slow ({} ms per frame) + 1 reconnecting \
         (every {} s) subscribers, node pid {pid}",
        url, o.rate_hz, o.duration_s, o.normal, o.slow_ms, o.reconnect_s
    );
    println!(
        "| t (s) | node RSS (MB) | Δ RSS since warm-up (kB) | p50 (µs) | p99 (µs) | max (µs) \
         | frames/s per normal sub | missed by normal subs | slow sub: frames/s, lag (s), missed \
         | node dropped (total) | reconnects |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|");
    let start = Instant::now();
    let mut ok = true;
    let mut rss_warm: Option<u64> = None;
    let mut rss_last = 0u64;
    let mut prev_received: Vec<u64> = vec![0; subs.len()];
    let mut prev_missed = 0u64;
    let mut prev_slow_missed = 0u64;
    let mut slow_received_before = 0u64;
    let mut tick = 1u64;
    let mut starved = Vec::new();
    while start.elapsed().as_secs_f64() < o.duration_s {
        let next = Duration::from_secs_f64(o.every_s * tick as f64);
        if let Some(d) = next.checked_sub(start.elapsed()) {
            thread::sleep(d);
        }
        let t = start.elapsed().as_secs_f64();
        let rss = rss_kb(pid).ok_or("the node is gone")?;
        rss_last = rss;
        if rss_warm.is_none() && t >= o.warmup_s {
            rss_warm = Some(rss);
        }
        let mut lat = Vec::new();
        let mut missed = 0;
        let mut per_sub = Vec::new();
        for (i, (k, s)) in subs.iter().enumerate() {
            let r = s.received.load(Relaxed);
            if *k == Kind::Normal {
                lat.append(&mut s.latencies_ns.lock().unwrap());
                missed += s.missed.load(Relaxed);
                per_sub.push(r - prev_received[i]);
            }
            prev_received[i] = r;
        }
        let slow = &subs[o.normal].1;
        let slow_rate = (slow.received.load(Relaxed) - slow_received_before) as f64 / o.every_s;
        slow_received_before = slow.received.load(Relaxed);
        let slow_lag_s = slow.last_latency_ns.load(Relaxed) as f64 / 1e9;
        lat.sort_unstable();
        let slow_missed = subs[o.normal].1.missed.load(Relaxed);
        let reconnects = subs[o.normal + 1].1.reconnects.load(Relaxed);
        // The last interval may be cut short by the master's end; the others must all see
        // frames, or the stream stalled.
        let full_interval = t + 1.0 < o.duration_s;
        if full_interval && per_sub.contains(&0) {
            starved.push(t);
        }
        let mean_rate =
            per_sub.iter().sum::<u64>() as f64 / per_sub.len().max(1) as f64 / o.every_s;
        println!(
            "| {:.0} | {:.1} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {:.0}, {:.1}, {} | {} | {} |",
            t,
            rss as f64 / 1024.0,
            rss_warm.map_or("(warm-up)".to_string(), |w| format!(
                "{:+}",
                rss as i64 - w as i64
            )),
            percentile(&lat, 0.5) as f64 / 1e3,
            percentile(&lat, 0.99) as f64 / 1e3,
            lat.last().copied().unwrap_or(0) as f64 / 1e3,
            mean_rate,
            missed - prev_missed,
            slow_rate,
            slow_lag_s,
            slow_missed - prev_slow_missed,
            node_dropped(&log).map_or("?".to_string(), |d| d.to_string()),
            reconnects,
        );
        prev_missed = missed;
        prev_slow_missed = slow_missed;
        tick += 1;
    }
    let sim_status = sim.0.wait().map_err(|e| e.to_string())?;
    let mut sim_err = String::new();
    std::io::Read::read_to_string(&mut sim.0.stderr.take().unwrap(), &mut sim_err).ok();
    stop.store(true, Relaxed);
    for t in threads {
        let _ = t.join();
    }
    // SIGTERM, as a service manager stops it: a clean exit with its totals.
    let killed = Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .map_err(|e| e.to_string())?;
    let deadline = Instant::now() + Duration::from_secs(10);
    let serve_status = loop {
        if let Some(s) = serve.0.try_wait().map_err(|e| e.to_string())? {
            break Some(s);
        }
        if Instant::now() > deadline {
            break None;
        }
        thread::sleep(Duration::from_millis(20));
    };
    thread::sleep(Duration::from_millis(100));
    let last_lines: Vec<String> = log.lock().unwrap().iter().rev().take(2).cloned().collect();
    println!(
        "master-sim: {}",
        sim_err.lines().last().unwrap_or("(nothing)")
    );
    for l in last_lines.iter().rev() {
        println!("node: {l}");
    }
    let normal_missed: u64 = subs[..o.normal]
        .iter()
        .map(|(_, s)| s.missed.load(Relaxed))
        .sum();
    let normal_received: Vec<u64> = subs[..o.normal]
        .iter()
        .map(|(_, s)| s.received.load(Relaxed))
        .collect();
    let growth = rss_warm.map(|w| rss_last as i64 - w as i64);
    println!(
        "summary: RSS growth after warm-up {} kB (limit {}), frames missed by normal \
         subscribers {normal_missed}, received per normal subscriber {:?}, slow subscriber \
         missed {}, reconnects {}, node exit {:?}",
        growth.map_or("?".to_string(), |g| g.to_string()),
        o.rss_growth_kb,
        normal_received,
        subs[o.normal].1.missed.load(Relaxed),
        subs[o.normal + 1].1.reconnects.load(Relaxed),
        serve_status,
    );
    if o.check {
        let mut fail = |why: String| {
            eprintln!("soak check failed: {why}");
            ok = false;
        };
        if !killed.success() || !serve_status.is_some_and(|s| s.success()) {
            fail(format!(
                "the node did not exit cleanly on SIGTERM: {serve_status:?}"
            ));
        }
        if !sim_status.success() {
            fail(format!("master-sim failed: {sim_err}"));
        }
        match growth {
            Some(g) if g <= o.rss_growth_kb as i64 => {}
            other => fail(format!("RSS grew by {other:?} kB after warm-up")),
        }
        if normal_missed > 0 {
            fail(format!("normal subscribers missed {normal_missed} frames"));
        }
        if normal_received.contains(&0) || !starved.is_empty() {
            fail(format!(
                "a normal subscriber received nothing in an interval (at t = {starved:?} s)"
            ));
        }
        if subs[o.normal + 1].1.reconnects.load(Relaxed) == 0 {
            fail("the reconnecting subscriber never reconnected".into());
        }
    }
    Ok(ok)
}
