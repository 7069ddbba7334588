//! Access to the set's shared memory: owner-only files, and a process of
//! another user cannot open the command topic.

use std::os::unix::fs::PermissionsExt;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::{TestSet, shm_entries};

const ENDLESS: &str = "scenarios/endless-square.toml";

/// Waits until the set has created its shared memory.
fn wait_for_shm(prefix: &str) -> Vec<std::path::PathBuf> {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let entries = shm_entries(prefix);
        if entries.len() > 10 || Instant::now() >= deadline {
            return entries;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn no_shared_memory_of_the_set_is_accessible_to_other_users() {
    let mut set = TestSet::new("shmmode");
    set.spawn(&["up", "--no-monitor", "--scenario", ENDLESS]);
    let entries = wait_for_shm(&set.prefix);
    assert!(!entries.is_empty(), "the set created no shared memory");
    for path in &entries {
        let mode = std::fs::metadata(path)
            .expect("metadata")
            .permissions()
            .mode()
            & 0o777;
        assert_eq!(mode & 0o077, 0, "{} has mode {mode:o}", path.display());
    }
    assert!(set.stop(Duration::from_secs(10)));
}

/// A throwaway system user for the test, removed on drop.
struct ThrowawayUser(String);

impl ThrowawayUser {
    fn create() -> Option<Self> {
        let name = format!("dodgert{}", std::process::id() % 100_000);
        let ok = Command::new("useradd")
            .args([
                "--system",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
                &name,
            ])
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self(name))
    }
}

impl Drop for ThrowawayUser {
    fn drop(&mut self) {
        let _ = Command::new("userdel").arg(&self.0).status();
    }
}

#[test]
fn a_process_of_another_user_cannot_open_the_command_topic() {
    if !nix::unistd::Uid::effective().is_root() {
        eprintln!("skipped: needs root to create a throwaway user");
        return;
    }
    let Some(user) = ThrowawayUser::create() else {
        eprintln!("skipped: useradd is not available");
        return;
    };
    let mut set = TestSet::new("otheruser");
    set.spawn(&["up", "--no-monitor", "--scenario", ENDLESS]);
    assert!(!wait_for_shm(&set.prefix).is_empty());
    // The binary under test must be reachable by the other user.
    let dir = tempfile::Builder::new()
        .prefix("dodger-access")
        .tempdir()
        .expect("dir");
    let binary = dir.path().join("dodger");
    std::fs::copy(crate::support::dodger(), &binary).expect("copy");
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).expect("chmod");
    std::fs::set_permissions(&binary, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let output = Command::new("runuser")
        .args(["-u", &user.0, "--"])
        .arg(&binary)
        .args([
            "echo",
            "cmd",
            "--count",
            "1",
            "--timeout",
            "3",
            "--prefix",
            &set.prefix,
        ])
        .current_dir("/")
        .output()
        .expect("runuser runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        !output.status.success() && stdout.trim().is_empty(),
        "another user read a command: status {}, stdout {stdout}, stderr {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(set.stop(Duration::from_secs(10)));
}
