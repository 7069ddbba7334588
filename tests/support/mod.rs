//! Running the real `dodger` binary in tests: each test gets its own
//! shared-memory prefix, a time bound, and on drop (also when the test
//! fails) its processes are killed and its `/dev/shm` entries removed.

// Each test binary uses a part of this module.
#![allow(dead_code)]

pub mod emulators;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// The `dodger` binary under test.
pub fn dodger() -> &'static str {
    env!("CARGO_BIN_EXE_dodger")
}

/// The workspace root (scenarios are found relative to it).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The recorded lidar data: `DODGER_DATA_DIR`, else `../shared/data/lidar`.
pub fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("DODGER_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/data/lidar"));
    dir.is_dir().then_some(dir)
}

/// A unique shared-memory prefix for one test.
pub fn unique_prefix(test: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let short: String = test
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(12)
        .collect();
    format!(
        "t{}{}{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed),
        short
    )
}

/// The `/dev/shm` entries of a prefix.
pub fn shm_entries(prefix: &str) -> Vec<PathBuf> {
    let start = format!("{prefix}_");
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&start))
        })
        .collect()
}

/// Processes whose command line mentions `needle`.
pub fn processes_with(needle: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        if pid == std::process::id() as i32 {
            continue;
        }
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if cmdline.contains(needle) {
            pids.push(pid);
        }
    }
    pids
}

/// Held by the test of a binary that drives a whole `dodger run` now: one
/// at a time, so that a binary holding several such tests loads the machine
/// no more than one run does (the real-time runs judge the robot's timing).
static WHOLE_RUN: Mutex<()> = Mutex::new(());

/// The right to drive a whole run; take it first thing (before the
/// emulators, whose worlds start with them), freed on drop.
pub struct RunSlot {
    _held: MutexGuard<'static, ()>,
}

impl RunSlot {
    /// Waits until no other test of the binary drives a run.
    pub fn take() -> Self {
        Self {
            _held: WHOLE_RUN.lock().unwrap_or_else(PoisonError::into_inner),
        }
    }
}

/// One test's service set (or any `dodger` command using its prefix).
pub struct TestSet {
    /// The shared-memory prefix.
    pub prefix: String,
    /// A folder for the test's files.
    pub dir: tempfile::TempDir,
    child: Option<Child>,
    companions: Vec<Child>,
    /// Environment variables every command of the set gets (a test's own
    /// `ROS_DOMAIN_ID`).
    pub env: Vec<(String, String)>,
}

impl TestSet {
    /// A fresh prefix and folder for test `name`.
    pub fn new(name: &str) -> Self {
        Self {
            prefix: unique_prefix(name),
            dir: tempfile::tempdir().expect("a temporary folder"),
            child: None,
            companions: Vec::new(),
            env: Vec::new(),
        }
    }

    /// `dodger <args> --prefix <prefix>` as a command, in the workspace root.
    pub fn command(&self, args: &[&str]) -> Command {
        let mut command = Command::new(dodger());
        command
            .args(args)
            .args(["--prefix", &self.prefix])
            .current_dir(root())
            .env("DODGER_LOG", "warn")
            .env_remove("DODGER_CONFIG")
            .envs(self.env.iter().map(|(k, v)| (k, v)));
        command
    }

    /// Starts `dodger <args>` with the given output streams.
    fn start(&self, args: &[&str], stdout: Stdio, stderr: Stdio) -> Child {
        self.command(args)
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .expect("dodger starts")
    }

    /// Runs `dodger <args>` to completion within `limit`, killing it after.
    pub fn run(&mut self, args: &[&str], limit: Duration) -> Output {
        self.child = Some(self.start(args, Stdio::piped(), Stdio::piped()));
        let deadline = Instant::now() + limit;
        loop {
            let child = self.child.as_mut().expect("just set");
            if let Ok(Some(_)) = child.try_wait() {
                break;
            }
            if Instant::now() >= deadline {
                panic!("dodger {args:?} did not finish within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let child = self.child.take().expect("just set");
        child.wait_with_output().expect("output")
    }

    /// Runs `dodger run <args> --summary-json <file>` to completion within
    /// `limit`, fails the test (with the run's stderr) unless it succeeded,
    /// and returns the run summary.
    pub fn run_summary(&mut self, args: &[&str], limit: Duration) -> serde_json::Value {
        let summary_path = self.dir.path().join("summary.json");
        let summary_arg = summary_path.to_str().expect("utf-8 path").to_string();
        let mut full = vec!["run"];
        full.extend_from_slice(args);
        full.extend_from_slice(&["--summary-json", &summary_arg]);
        let output = self.run(&full, limit);
        assert!(
            output.status.success(),
            "dodger run failed: {}\n{}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        );
        let text = std::fs::read_to_string(&summary_path).expect("summary written");
        serde_json::from_str(&text).expect("summary is JSON")
    }

    /// Starts `dodger <args>` in the background (stopped on drop).
    pub fn spawn(&mut self, args: &[&str]) {
        self.child = Some(self.start(args, Stdio::null(), Stdio::inherit()));
    }

    /// Starts `dodger <args> --prefix <prefix>` beside the main process
    /// (a device emulator), killed on drop.
    pub fn spawn_companion(&mut self, args: &[&str]) {
        let child = self.start(args, Stdio::null(), Stdio::inherit());
        self.companions.push(child);
    }

    /// Stops the companions with SIGTERM, waiting at most `limit` for
    /// each; returns whether all exited by themselves.
    pub fn stop_companions(&mut self, limit: Duration) -> bool {
        let mut clean = true;
        for mut child in self.companions.drain(..) {
            clean &= terminate(&mut child, limit);
        }
        clean
    }

    /// Kills the companions at once (SIGKILL), as a crash would.
    pub fn kill_companions(&mut self) {
        for mut child in self.companions.drain(..) {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// The background process's id.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Stops the background process with SIGTERM and waits for it (at most
    /// `limit`); returns whether it exited by itself.
    pub fn stop(&mut self, limit: Duration) -> bool {
        match self.child.take() {
            Some(mut child) => terminate(&mut child, limit),
            None => true,
        }
    }

    /// Fails the test if anything of the set's prefix is left in `/dev/shm`.
    pub fn assert_no_shm_left(&self) {
        let left = shm_entries(&self.prefix);
        assert!(left.is_empty(), "left: {left:?}");
    }

    /// Stops the companions (each must exit by itself on SIGTERM within
    /// 5 s), then fails the test if a process of the set or anything of
    /// its prefix in `/dev/shm` is left.
    pub fn assert_stops_clean(&mut self) {
        assert!(
            self.stop_companions(Duration::from_secs(5)),
            "the companions stop on SIGTERM"
        );
        assert!(
            self.wait_for_no_processes(Duration::from_secs(5))
                .is_empty()
        );
        self.assert_no_shm_left();
    }

    /// Waits up to `limit` for the set's processes to be gone.
    pub fn wait_for_no_processes(&self, limit: Duration) -> Vec<i32> {
        let deadline = Instant::now() + limit;
        loop {
            let left = processes_with(&self.prefix);
            if left.is_empty() || Instant::now() >= deadline {
                return left;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for TestSet {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        for mut child in self.companions.drain(..) {
            let _ = child.kill();
            let _ = child.wait();
        }
        // Children of a killed launcher get SIGTERM from the kernel; make
        // sure, then clean up what they left.
        for pid in processes_with(&self.prefix) {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(pid),
                nix::sys::signal::Signal::SIGKILL,
            );
        }
        std::thread::sleep(Duration::from_millis(100));
        if let Ok(config) = runtime::ipc::iceoryx2_config(&self.prefix) {
            runtime::ipc::cleanup_dead_nodes(&config);
        }
        for path in shm_entries(&self.prefix) {
            let _ = std::fs::remove_file(path);
        }
        // The run plan a killed launcher left behind.
        let stem = services::launcher::plan_file_stem(&self.prefix);
        for entry in std::fs::read_dir(std::env::temp_dir())
            .into_iter()
            .flatten()
            .flatten()
        {
            if entry.file_name().to_string_lossy().starts_with(&stem) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// Sends `child` SIGTERM and waits at most `limit` for it to exit, then
/// kills it; returns whether it exited by itself.
pub fn terminate(child: &mut Child, limit: Duration) -> bool {
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    );
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    false
}

/// `key="<path>"`, a `--set` value naming a file.
pub fn path_setting(key: &str, path: &Path) -> String {
    format!("{key}={:?}", path.to_str().expect("utf-8 path"))
}

/// Runs `command` to completion with piped output, killing it if it is
/// still running after `limit` (then the test fails).
pub fn output_within(mut command: Command, limit: Duration) -> Output {
    let mut child = command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the command starts");
    let deadline = Instant::now() + limit;
    while child
        .try_wait()
        .expect("the child can be waited for")
        .is_none()
    {
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{command:?} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}
