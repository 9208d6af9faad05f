//! How a server runs: the tokio runtime (sleeping worker threads or one busy-polling
//! thread, optionally pinned to a CPU) and a server on its own thread for callers that
//! are not async.

use super::{NodeEngine, Server, ServerConfig, ServerError, ServerHandle};

/// How the server's tokio runtime waits for work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RuntimeMode {
    /// A multi-threaded runtime with this many workers that sleep in `epoll_wait` when
    /// idle. Costs no CPU at rest, but every sample that arrives after a pause pays the
    /// kernel's wake-up of a sleeping thread (tens to hundreds of µs on a VM), once for
    /// the reader and once for the subscriber's writer.
    Threads(usize),
    /// One thread that never sleeps: a task that only yields keeps the scheduler polling
    /// the sockets with a zero timeout, so a sample is read within microseconds of its
    /// arrival and the subscriber's writer runs on the same thread right after the
    /// mapping (no cross-thread hand-off). Costs one CPU core, always; meant for the real
    /// loop on a machine with a core to spare.
    BusyPoll {
        /// Pin the thread to this CPU (Linux; see [`pin_current_thread`]), so that it
        /// keeps its core instead of being time-sliced with other threads.
        cpu: Option<usize>,
    },
}

impl RuntimeMode {
    /// Build the runtime.
    pub fn build(self) -> std::io::Result<tokio::runtime::Runtime> {
        match self {
            RuntimeMode::Threads(n) => tokio::runtime::Builder::new_multi_thread()
                .worker_threads(n.max(1))
                .thread_name("iom-net")
                .enable_all()
                .build(),
            RuntimeMode::BusyPoll { .. } => tokio::runtime::Builder::new_current_thread()
                .enable_all()
                // Check the I/O driver on every scheduler tick, not every 61st.
                .event_interval(1)
                .build(),
        }
    }

    /// Start what the mode needs inside the runtime (call from within it, before
    /// serving): the spinning task of [`RuntimeMode::BusyPoll`], nothing otherwise.
    /// A pinning failure (no such CPU, not Linux) is returned; the server still runs.
    pub fn start(self) -> std::io::Result<()> {
        if let RuntimeMode::BusyPoll { cpu } = self {
            tokio::spawn(spin());
            if let Some(c) = cpu {
                return pin_current_thread(c);
            }
        }
        Ok(())
    }
}

/// Restrict the calling thread to one CPU (`sched_setaffinity`). Linux only; elsewhere
/// an `Unsupported` error.
pub fn pin_current_thread(cpu: usize) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("CPU {cpu} out of range"),
            ));
        }
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes within it (the
        // index is checked above); sched_setaffinity reads `size_of::<cpu_set_t>()` bytes
        // of it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = cpu;
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "CPU pinning is only implemented on Linux",
        ))
    }
}

/// Yield forever. `yield_now` defers the task, and a current-thread scheduler with
/// deferred tasks parks with a zero timeout, i.e. polls epoll and the timers without
/// sleeping: the busy-poll of [`RuntimeMode::BusyPoll`].
async fn spin() {
    loop {
        tokio::task::yield_now().await;
    }
}

/// A server on its own runtime thread, for callers that are not async (the app, benches).
pub struct RunningServer {
    handle: ServerHandle,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RunningServer {
    /// Bind and start on a new thread with a multi-threaded runtime of `worker_threads`.
    pub fn spawn(
        cfg: ServerConfig,
        engine: Box<dyn NodeEngine>,
        worker_threads: usize,
    ) -> Result<RunningServer, ServerError> {
        Self::spawn_with(cfg, engine, RuntimeMode::Threads(worker_threads))
    }

    /// Bind and start on a new thread with a runtime of the given mode.
    pub fn spawn_with(
        cfg: ServerConfig,
        engine: Box<dyn NodeEngine>,
        mode: RuntimeMode,
    ) -> Result<RunningServer, ServerError> {
        let rt = mode.build().map_err(ServerError::Runtime)?;
        let server = rt.block_on(Server::bind(cfg, engine))?;
        let handle = server.handle();
        let thread = std::thread::Builder::new()
            .name("iom-net-main".into())
            .spawn(move || {
                rt.block_on(async move {
                    // A failed pin leaves an unpinned busy-poll server: still correct.
                    let _ = mode.start();
                    server.run(std::future::pending()).await
                })
            })
            .map_err(ServerError::Runtime)?;
        Ok(RunningServer {
            handle,
            thread: Some(thread),
        })
    }

    /// The handle.
    pub fn handle(&self) -> &ServerHandle {
        &self.handle
    }

    /// Shut down and wait for the thread.
    pub fn stop(mut self) {
        self.stop_inner();
    }

    fn stop_inner(&mut self) {
        self.handle.shutdown();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RunningServer {
    fn drop(&mut self) {
        self.stop_inner();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn pinning() {
        // On a thread of its own: the test harness's thread keeps its affinity.
        std::thread::spawn(|| {
            pin_current_thread(0).expect("CPU 0 exists");
            assert!(pin_current_thread(1 << 20).is_err());
        })
        .join()
        .unwrap();
    }
}
