//! The device emulators as test companions: `dodger emulate lidar` and
//! `dodger emulate wheels` started beside a set, waited for until their
//! pty link (or TCP address) exists, stopped with SIGTERM (or killed on
//! drop).

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use super::{TestSet, terminate};

/// How long an emulator gets to make its link.
const START_LIMIT: Duration = Duration::from_secs(20);

/// Waits until `link` exists (as a link: its target may be a pty).
pub fn wait_for_link(link: &Path) {
    let deadline = Instant::now() + START_LIMIT;
    while std::fs::symlink_metadata(link).is_err() {
        assert!(Instant::now() < deadline, "no pty linked at {link:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

impl TestSet {
    /// Starts `dodger emulate lidar --protocol rplidar` serving
    /// `scenario`'s world at `link`, as a companion of the set, and waits
    /// for its link.
    pub fn start_rplidar_emulator(&mut self, scenario: &str, link: &Path) {
        self.spawn_companion(&[
            "emulate",
            "lidar",
            "--protocol",
            "rplidar",
            "--scenario",
            scenario,
            "--pty-link",
            link.to_str().expect("utf-8 path"),
        ]);
        wait_for_link(link);
    }

    /// Starts `dodger emulate lidar --driver hokuyo` serving `scenario`'s
    /// world on a loopback TCP port, as a companion of the set, and returns
    /// the address it listens on.
    pub fn start_hokuyo_emulator(&mut self, scenario: &str) -> String {
        let address_file = self.dir.path().join("hokuyo-address");
        self.spawn_companion(&[
            "emulate",
            "lidar",
            "--driver",
            "hokuyo",
            "--scenario",
            scenario,
            "--listen",
            "127.0.0.1:0",
            "--address-file",
            address_file.to_str().expect("utf-8 path"),
        ]);
        let deadline = Instant::now() + START_LIMIT;
        loop {
            match std::fs::read_to_string(&address_file) {
                Ok(text) if text.contains(':') => return text,
                _ => {}
            }
            assert!(Instant::now() < deadline, "the emulator wrote no address");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// A `dodger emulate wheels` process whose log is kept, stopped on drop.
pub struct WheelEmulator {
    child: Option<Child>,
    link: PathBuf,
}

impl WheelEmulator {
    /// Starts a board speaking `protocol` (`roboclaw`, `odrive`) at `link`
    /// for `set`, with its defaults (10000 counts, 2 turns per metre), and
    /// waits for its link.
    pub fn start(set: &TestSet, protocol: &str, link: &Path) -> Self {
        let child = set
            .command(&[
                "emulate",
                "wheels",
                "--protocol",
                protocol,
                "--pty-link",
                link.to_str().expect("utf-8 path"),
            ])
            .env("DODGER_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the emulator starts");
        let emulator = Self {
            child: Some(child),
            link: link.to_path_buf(),
        };
        wait_for_link(link);
        emulator
    }

    /// SIGTERM, then its log.
    pub fn stop(mut self) -> String {
        let mut child = self.child.take().expect("running");
        terminate(&mut child, Duration::from_secs(10));
        let output = child.wait_with_output().expect("output");
        assert!(!self.link.exists(), "the emulator removes its link");
        String::from_utf8_lossy(&output.stderr).into_owned()
    }
}

impl Drop for WheelEmulator {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The number after `key=` in an emulator's log (its last report line).
pub fn logged_count(log: &str, key: &str) -> u64 {
    log.rsplit(&format!("{key}="))
        .next()
        .filter(|_| log.contains(&format!("{key}=")))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no {key} in the emulator's log:\n{log}"))
}
