//! What the tests of this package share: a unique shared-memory prefix
//! removed on drop with a folder for the pseudo-terminal links, a loop that
//! drives a device-paced lidar driver the way the lidar process does (its
//! descriptor polled beside a 10 ms tick), the recorded data, and in
//! [`bags`] and [`wheels`] small ROS 1 bags and emulated motor controllers.

pub mod bags;
pub mod wheels;

use std::os::fd::AsFd;
use std::path::PathBuf;

use ipc_types::LaserScan;
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use runtime::clock::monotonic_ns;
use runtime::ipc::{TopicPublisher, cleanup_dead_nodes, file_prefix, iceoryx2_config};
use services::config::{LidarConfig, RplidarScanMode};
use services::drivers::LidarDriver;

/// A unique prefix and a temporary folder; on drop, what the test left in
/// `/dev/shm` is removed.
pub struct Place {
    /// The prefix.
    pub prefix: String,
    /// The folder.
    pub dir: tempfile::TempDir,
}

impl Place {
    /// For test `name`.
    pub fn new(name: &str) -> Self {
        Self {
            prefix: format!("svc{}{name}", std::process::id()),
            dir: tempfile::tempdir().expect("a temporary folder"),
        }
    }

    /// A path for a pseudo-terminal link.
    pub fn link(&self) -> PathBuf {
        self.dir.path().join("ttyRPLIDAR")
    }

    /// An RPLIDAR configuration for the link.
    pub fn rplidar_config(&self, mode: RplidarScanMode) -> LidarConfig {
        LidarConfig {
            driver: services::config::DriverKind::Rplidar,
            port: Some(self.link()),
            baud: 1_000_000,
            scan_mode: mode,
            ..LidarConfig::default()
        }
    }
}

impl Drop for Place {
    fn drop(&mut self) {
        if let Ok(config) = iceoryx2_config(&self.prefix) {
            cleanup_dead_nodes(&config);
        }
        let start = format!("{}_", file_prefix(&self.prefix));
        for entry in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            if entry.file_name().to_string_lossy().starts_with(&start) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// Drives `driver` for `duration_ns` (or until `stop` says so after a
/// wake-up), as the lidar loop does; returns the scans it published.
pub fn drive(
    driver: &mut dyn LidarDriver,
    scans: &mut TopicPublisher<LaserScan>,
    duration_ns: u64,
    mut stop: impl FnMut(u64) -> bool,
) -> u64 {
    let end = monotonic_ns() + duration_ns;
    let mut next_tick = monotonic_ns() + driver.tick_period_ns();
    let mut published = 0;
    while monotonic_ns() < end {
        let wait_ms = next_tick.saturating_sub(monotonic_ns()).div_ceil(1_000_000);
        let readable = match driver.device() {
            Some(fd) => {
                let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLIN)];
                let n = poll(
                    &mut fds,
                    PollTimeout::try_from(wait_ms).unwrap_or(PollTimeout::MAX),
                )
                .unwrap_or(0);
                n > 0
            }
            None => {
                std::thread::sleep(std::time::Duration::from_millis(wait_ms));
                false
            }
        };
        if readable {
            let outcome = driver
                .on_readable(monotonic_ns(), scans)
                .expect("on_readable");
            published += u64::from(outcome.scan.is_some());
        }
        if monotonic_ns() >= next_tick {
            let outcome = driver.tick(next_tick, scans).expect("tick");
            published += u64::from(outcome.scan.is_some());
            next_tick += driver.tick_period_ns();
        }
        if stop(published) {
            break;
        }
    }
    published
}

/// The recorded file `name` in `DODGER_DATA_DIR` (default: `shared/data/lidar` beside the
/// workspace), or `None` after saying plainly that the test is skipped.
pub fn data_file(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("DODGER_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../shared/data/lidar"
            ))
        });
    let path = dir.join(name);
    if path.is_file() {
        Some(path)
    } else {
        println!("skipped: {} is not there", path.display());
        None
    }
}
