//! `dodger bench memory`: what the resident memory of each service process
//! is made of. Starts the set (`dodger up` with its own prefix), lets it
//! settle, reads every service's `/proc/PID/smaps` and `status`, stops the
//! set and prints, per service, the resident set (RSS), its proportional
//! share (PSS: a page shared by n processes counts 1/n in each), the
//! private part, and the RSS split by what is mapped: the `dodger` binary,
//! other files (shared libraries), the iceoryx2 shared-memory segments
//! (`/dev/shm`, counted in the RSS of every process that touched them but
//! shared), and anonymous memory (heap, thread stacks, the allocator's
//! arenas); then locked memory and threads.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde::Serialize;
use services::process::ServiceProgram;

/// `dodger bench memory`
#[derive(Debug, Clone, Args)]
pub struct MemoryArgs {
    /// How long the set runs before it is measured, s (its buffers fill
    /// and its threads start in the first second).
    #[arg(long, default_value_t = 5.0)]
    pub settle_s: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Arguments passed on to `dodger up` (after `--`), e.g.
    /// `-- --set monitor.live=false`.
    #[arg(last = true)]
    pub up_args: Vec<String>,
}

/// Sizes of one kind of mapping, KiB.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Sizes {
    /// Resident.
    pub rss_kib: u64,
    /// Proportional share.
    pub pss_kib: u64,
    /// Resident pages only this process maps.
    pub private_kib: u64,
    /// Locked (mlock).
    pub locked_kib: u64,
}

impl Sizes {
    fn add(&mut self, other: &Sizes) {
        self.rss_kib += other.rss_kib;
        self.pss_kib += other.pss_kib;
        self.private_kib += other.private_kib;
        self.locked_kib += other.locked_kib;
    }
}

/// A process's memory, split by what is mapped.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Breakdown {
    /// Everything.
    pub total: Sizes,
    /// The executable's own mappings (text, read-only data, data).
    pub binary: Sizes,
    /// Other file mappings (shared libraries, locale files).
    pub files: Sizes,
    /// Shared-memory segments under `/dev/shm` (iceoryx2's).
    pub shared_memory: Sizes,
    /// Anonymous memory: heap, thread stacks, allocator arenas.
    pub anonymous: Sizes,
    /// The main thread's stack, vDSO and the like.
    pub other: Sizes,
}

/// Adds up `/proc/PID/smaps` text; `executable` is the binary's path as
/// the kernel shows it in the mappings.
pub fn breakdown(smaps: &str, executable: &str) -> Breakdown {
    let mut out = Breakdown::default();
    let mut current = Sizes::default();
    let mut kind: Option<fn(&mut Breakdown) -> &mut Sizes> = None;
    let flush = |out: &mut Breakdown, kind: Option<fn(&mut Breakdown) -> &mut Sizes>, s: &Sizes| {
        if let Some(kind) = kind {
            kind(out).add(s);
            out.total.add(s);
        }
    };
    for line in smaps.lines() {
        let mut fields = line.split_whitespace();
        let Some(first) = fields.next() else { continue };
        if first.contains('-') && !first.ends_with(':') {
            // A mapping's header: address range, perms, offset, dev, inode, path.
            flush(&mut out, kind, &current);
            current = Sizes::default();
            let path = fields.nth(4).unwrap_or("");
            kind = Some(if path.is_empty() {
                |b| &mut b.anonymous
            } else if path == executable {
                |b| &mut b.binary
            } else if path.starts_with("/dev/shm/") {
                |b| &mut b.shared_memory
            } else if path == "[heap]" {
                |b| &mut b.anonymous
            } else if path.starts_with('/') {
                |b| &mut b.files
            } else {
                |b| &mut b.other
            });
            continue;
        }
        let value: u64 = fields.next().and_then(|v| v.parse().ok()).unwrap_or(0);
        match first {
            "Rss:" => current.rss_kib = value,
            "Pss:" => current.pss_kib = value,
            "Private_Clean:" | "Private_Dirty:" => current.private_kib += value,
            "Locked:" => current.locked_kib = value,
            _ => {}
        }
    }
    flush(&mut out, kind, &current);
    out
}

/// One service's figures.
#[derive(Debug, Clone, Serialize)]
pub struct ServiceMemory {
    /// The service.
    pub service: String,
    /// Its process id when measured.
    pub pid: i32,
    /// Threads.
    pub threads: u32,
    /// Its memory.
    pub memory: Breakdown,
}

/// `dodger bench memory`.
pub fn run(args: &MemoryArgs) -> Result<()> {
    let executable = std::env::current_exe().context("cannot find the dodger executable")?;
    let prefix = format!("dodger-memory-{}", std::process::id());
    let mut launcher = SetGuard(
        Command::new(&executable)
            .arg("up")
            .arg("--prefix")
            .arg(&prefix)
            .args(&args.up_args)
            .stdout(Stdio::null())
            .spawn()
            .context("cannot start `dodger up`")?,
    );
    let launcher_pid = launcher.0.id() as i32;
    std::thread::sleep(Duration::from_secs_f64(args.settle_s.max(0.0)));
    if let Some(status) = launcher.0.try_wait()? {
        bail!("`dodger up` ended before it was measured: {status}");
    }
    // The executable the launcher starts the services with.
    let program = ServiceProgram::beside(&executable);
    let shown = program.executable.display().to_string();
    let mut services = Vec::new();
    for pid in children(launcher_pid)? {
        let Some(service) = service_name(pid, &program) else {
            continue;
        };
        let smaps = std::fs::read_to_string(format!("/proc/{pid}/smaps"))
            .with_context(|| format!("cannot read /proc/{pid}/smaps"))?;
        services.push(ServiceMemory {
            service,
            pid,
            threads: threads(pid).unwrap_or(0),
            memory: breakdown(&smaps, &shown),
        });
    }
    services.sort_by(|a, b| a.service.cmp(&b.service));
    launcher.stop();
    if services.is_empty() {
        bail!("`dodger up` started no service to measure");
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&services)?);
    } else {
        println!("services run by {shown}");
        print_table(&services);
    }
    Ok(())
}

fn print_table(services: &[ServiceMemory]) {
    let mib = |kib: u64| kib as f64 / 1024.0;
    println!(
        "{:<18} {:>7} {:>7} {:>8} | RSS of: {:>7} {:>7} {:>7} {:>7} {:>7} | {:>7} {:>7}",
        "MiB",
        "RSS",
        "PSS",
        "private",
        "binary",
        "files",
        "shm",
        "anon",
        "other",
        "locked",
        "threads"
    );
    for s in services {
        let m = &s.memory;
        println!(
            "{:<18} {:>7.2} {:>7.2} {:>8.2} |         {:>7.2} {:>7.2} {:>7.2} {:>7.2} {:>7.2} | {:>7.2} {:>7}",
            s.service,
            mib(m.total.rss_kib),
            mib(m.total.pss_kib),
            mib(m.total.private_kib),
            mib(m.binary.rss_kib),
            mib(m.files.rss_kib),
            mib(m.shared_memory.rss_kib),
            mib(m.anonymous.rss_kib),
            mib(m.other.rss_kib),
            mib(m.total.locked_kib),
            s.threads
        );
    }
}

/// Processes whose parent is `parent`.
fn children(parent: i32) -> Result<Vec<i32>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").context("cannot read /proc")? {
        let Ok(entry) = entry else { continue };
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<i32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // `pid (comm) state ppid ...`; comm may hold spaces and parentheses.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<i32>().ok());
        if ppid == Some(parent) {
            out.push(pid);
        }
    }
    Ok(out)
}

/// The service process `pid` runs, if `program` started it.
fn service_name(pid: i32, program: &ServiceProgram) -> Option<String> {
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    let args: Vec<&str> = cmdline
        .split(|&b| b == 0)
        .map(|a| std::str::from_utf8(a).unwrap_or(""))
        .collect();
    let leading = program.leading_args.iter().map(String::as_str);
    if !args
        .get(1..)?
        .iter()
        .copied()
        .take(program.leading_args.len())
        .eq(leading)
    {
        return None;
    }
    args.get(1 + program.leading_args.len())
        .map(|name| name.to_string())
}

fn threads(pid: i32) -> Option<u32> {
    let status =
        std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("Threads:"))
        .and_then(|v| v.trim().parse().ok())
}

/// The launcher, stopped with SIGTERM (then SIGKILL after 10 s) when
/// dropped, so a failing bench leaves no set running.
struct SetGuard(Child);

impl SetGuard {
    fn stop(&mut self) {
        if matches!(self.0.try_wait(), Ok(Some(_))) {
            return;
        }
        let pid = Pid::from_raw(self.0.id() as i32);
        let _ = kill(pid, Signal::SIGTERM);
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if matches!(self.0.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Drop for SetGuard {
    fn drop(&mut self) {
        self.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMAPS: &str = "\
55d0c0000000-55d0c0100000 r-xp 00000000 08:01 1234                       /opt/dodger
Rss:                 800 kB
Pss:                 400 kB
Private_Clean:       100 kB
Private_Dirty:         0 kB
Locked:                0 kB
7f0000000000-7f0000200000 rw-s 00000000 00:19 77                         /dev/shm/iox2_abc.data
Rss:                2048 kB
Pss:                 512 kB
Private_Clean:         0 kB
Private_Dirty:         0 kB
Locked:             2048 kB
7f0000400000-7f0000500000 rw-p 00000000 00:00 0 
Rss:                 300 kB
Pss:                 300 kB
Private_Clean:         0 kB
Private_Dirty:       300 kB
Locked:                0 kB
7f0000600000-7f0000700000 r-xp 00000000 08:01 99                         /usr/lib/libc.so.6
Rss:                 900 kB
Pss:                 100 kB
Private_Clean:         0 kB
Private_Dirty:         8 kB
Locked:                0 kB
7ffd00000000-7ffd00021000 rw-p 00000000 00:00 0                          [stack]
Rss:                  40 kB
Pss:                  40 kB
Private_Clean:         0 kB
Private_Dirty:        40 kB
Locked:                0 kB
";

    #[test]
    fn smaps_add_up_by_what_is_mapped() {
        let b = breakdown(SMAPS, "/opt/dodger");
        assert_eq!(b.binary.rss_kib, 800);
        assert_eq!(b.binary.private_kib, 100);
        assert_eq!(b.shared_memory.rss_kib, 2048);
        assert_eq!(b.shared_memory.pss_kib, 512);
        assert_eq!(b.shared_memory.locked_kib, 2048);
        assert_eq!(b.anonymous.rss_kib, 300);
        assert_eq!(b.files.rss_kib, 900);
        assert_eq!(b.other.rss_kib, 40);
        assert_eq!(b.total.rss_kib, 800 + 2048 + 300 + 900 + 40);
        assert_eq!(b.total.pss_kib, 400 + 512 + 300 + 100 + 40);
        assert_eq!(b.total.private_kib, 100 + 300 + 8 + 40);
    }
}
