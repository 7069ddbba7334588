//! (A) The bare hop: the sender thread here, the receiving peer process,
//! and the bare tickers standing for our set's background loops.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use ipc_types::{LaserScan, Message, VelocityCommand};
use runtime::clock::monotonic_ns;
use runtime::ipc::iceoryx2_config;

use super::super::peer::{self, END_SEQ, PeerReport};
use super::super::{ChildGuard, LatencyArgs, Payload, ThreadSetup, TickerArgs, setup_thread};
use super::report::Background;
use super::{PREFIX, join};

/// What one round of the bare hop measured.
#[derive(Debug, Clone)]
pub struct BareRound {
    /// Messages sent (the end marker not counted).
    pub sent: u64,
    /// The sending thread's scheduling.
    pub sender: ThreadSetup,
    /// What the receiving process measured.
    pub peer: PeerReport,
}

/// (A): one round of the bare hop, sender here, receiver in a peer
/// process, the background tickers in two more.
pub fn bare_hop(
    args: &LatencyArgs,
    sender: &(Option<u8>, Vec<usize>),
    peer: &(Option<u8>, Vec<usize>),
    samples: u64,
    (rate_hz, tick_hz): (f64, f64),
    background: &[Background],
) -> Result<BareRound> {
    let exe = std::env::current_exe().context("cannot find dodger")?;
    let _tickers = background
        .iter()
        .map(|b| {
            let mut command = Command::new(&exe);
            command
                .args(["bench", "ticker", "--rate-hz", &b.rate_hz.to_string()])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            if let Some(p) = b.fifo_priority {
                command.args(["--fifo-priority", &p.to_string()]);
            }
            if !b.cpus.is_empty() {
                command.args(["--cpus", &join(&b.cpus)]);
            }
            ChildGuard::spawn(&format!("the {} ticker", b.stands_for), &mut command)
        })
        .collect::<Result<Vec<_>>>()?;
    let service = format!("{PREFIX}/bare-hop-{}", std::process::id());
    let mut command = Command::new(&exe);
    command
        .args(["bench", "peer", "--prefix", PREFIX, "--service", &service])
        .args(["--payload", args.payload.name()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(p) = peer.0 {
        command.args(["--fifo-priority", &p.to_string()]);
    }
    if !peer.1.is_empty() {
        command.args(["--cpus", &join(&peer.1)]);
    }
    let peer_process = ChildGuard::spawn("the bare-hop peer", &mut command)?;
    let tick_ns = (1e9 / tick_hz).round() as u64;
    let ticks_per_message = (tick_hz / rate_hz).round().max(1.0) as u64;
    let (payload, (fifo, cpus)) = (args.payload, sender.clone());
    // The sender runs on its own thread so its scheduling never reaches
    // the processes this one starts later (children inherit the policy).
    let sender = std::thread::Builder::new()
        .name("bare-hop-sender".into())
        .spawn(move || -> Result<(u64, ThreadSetup)> {
            let setup = setup_thread(fifo, &cpus);
            let pace = Pace {
                samples,
                tick_ns,
                ticks_per_message,
            };
            let sent = match payload {
                Payload::Scan => send::<LaserScan>(&service, pace)?,
                Payload::Small => send::<VelocityCommand>(&service, pace)?,
            };
            Ok((sent, setup))
        })
        .context("cannot start the sender thread")?;
    let sent = sender
        .join()
        .map_err(|_| anyhow!("the bare-hop sender panicked"));
    let printed = peer_process.finish(Duration::from_secs(10));
    let (sent, sender) = sent??;
    let peer = peer::parse_report(&printed?)?;
    Ok(BareRound { sent, sender, peer })
}

/// When the bare sender wakes and sends.
#[derive(Debug, Clone, Copy)]
struct Pace {
    /// Messages to send.
    samples: u64,
    /// Its tick period, ns (the sim lidar's physics step).
    tick_ns: u64,
    /// Ticks from one message to the next.
    ticks_per_message: u64,
}

/// Sends `pace.samples` messages, waking every `pace.tick_ns` on absolute
/// deadlines and sending on every `ticks_per_message`-th tick, then the
/// end message. Returns the messages sent.
fn send<T: Message>(service: &str, pace: Pace) -> Result<u64> {
    let config = iceoryx2_config(PREFIX)?;
    let node = peer::node(&config, "bench-sender")?;
    let (data, events) = peer::open_hop::<T>(&node, service)?;
    let publisher = data
        .publisher_builder()
        .max_loaned_samples(2)
        .create()
        .map_err(|e| anyhow!("publisher: {e:?}"))?;
    let notifier = events
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("notifier: {e:?}"))?;
    use iceoryx2::prelude::PortFactory as _;
    let give_up = Instant::now() + Duration::from_secs(10);
    while data.dynamic_config().number_of_subscribers() == 0
        || events.dynamic_config().number_of_listeners() == 0
    {
        if Instant::now() >= give_up {
            bail!("the bare-hop peer did not connect within 10 s");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let start_ns = monotonic_ns();
    let mut k = 0;
    let mut tick = 0u64;
    while k <= pace.samples {
        tick += 1;
        sleep_until(start_ns + tick * pace.tick_ns);
        if !tick.is_multiple_of(pace.ticks_per_message) {
            continue;
        }
        let sample = publisher
            .loan_uninit()
            .map_err(|e| anyhow!("loan: {e:?}"))?;
        let mut sample = sample.write_payload(T::zeroed());
        let header = sample.payload_mut().header_mut();
        header.seq = if k == pace.samples { END_SEQ } else { k };
        header.publish_time_ns = monotonic_ns();
        sample.send().map_err(|e| anyhow!("send: {e:?}"))?;
        notifier.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
        k += 1;
    }
    Ok(pace.samples)
}

/// Sleeps until `deadline_ns` on `CLOCK_MONOTONIC` (absolute, no drift).
pub fn sleep_until(deadline_ns: u64) {
    let at = nix::sys::time::TimeSpec::from_duration(Duration::from_nanos(deadline_ns));
    while monotonic_ns() < deadline_ns {
        let _ = nix::time::clock_nanosleep(
            nix::time::ClockId::CLOCK_MONOTONIC,
            nix::time::ClockNanosleepFlags::TIMER_ABSTIME,
            &at,
        );
    }
}

/// `dodger bench ticker` (hidden): wakes at `--rate-hz` on absolute
/// deadlines and sleeps again, doing nothing else, until killed; a stand-in
/// for one of our set's background loops beside the bare hop.
pub fn ticker(args: &TickerArgs) -> Result<()> {
    if !(args.rate_hz > 0.0 && args.rate_hz <= 100_000.0) {
        bail!("--rate-hz must be above 0 and at most 100000");
    }
    let setup = setup_thread(args.fifo_priority, &args.cpus);
    for warning in &setup.warnings {
        eprintln!("dodger bench ticker: {warning}");
    }
    let period_ns = (1e9 / args.rate_hz).round() as u64;
    let start_ns = monotonic_ns();
    for k in 1.. {
        sleep_until(start_ns + k * period_ns);
    }
    Ok(())
}
