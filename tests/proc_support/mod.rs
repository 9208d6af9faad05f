//! Child processes of the process tests: the binary under test, killed when dropped so
//! that a failing test leaves nothing running, `serve` started with its URL read back, and
//! waits with a bound, so that a command that should stop (or refuse to start) cannot
//! hang the suite.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_iom-viz");

/// A child process killed when dropped.
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Start `iom-viz serve --bind BIND --stats-every 0 EXTRA…` and read the URL its first
/// line on stdout gives.
pub fn spawn_serve(bind: &str, extra: &[&str], stderr: Stdio) -> (KillOnDrop, String) {
    let mut serve = KillOnDrop(
        Command::new(BIN)
            .args(["serve", "--bind", bind, "--stats-every", "0"])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .expect("serve starts"),
    );
    let mut line = String::new();
    BufReader::new(serve.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .trim()
        .strip_prefix("iom-viz serve: listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    (serve, url)
}

/// Run `cmd` to its end and collect its output (read while it runs, so a talkative
/// command cannot stall on a full pipe); one still running after `wait` is killed and
/// the test fails.
pub fn output_within(cmd: &mut Command, wait: Duration) -> Output {
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    let pid = child.id();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(wait) {
        Ok(out) => out.expect("output"),
        Err(_) => {
            let _ = Command::new("kill")
                .args(["-KILL", &pid.to_string()])
                .status();
            let out = rx.recv().ok().and_then(Result::ok);
            panic!(
                "still running after {wait:?}; stderr:\n{}",
                out.map_or(String::new(), |o| String::from_utf8_lossy(&o.stderr)
                    .into_owned())
            );
        }
    }
}

/// Wait for `child` to exit, at most `wait`.
pub fn wait_exit(child: &mut Child, wait: Duration) -> ExitStatus {
    let deadline = Instant::now() + wait;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < deadline, "did not stop within {wait:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The output of a child already started (its output piped) once it ends; one still
/// running after `wait` is killed and its output so far returned.
pub fn output_of(mut child: Child, wait: Duration) -> Output {
    let deadline = Instant::now() + wait;
    while child.try_wait().expect("wait").is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    child.wait_with_output().expect("output")
}
