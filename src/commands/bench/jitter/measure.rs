//! Our loop, as the lidar runs it ([`Ticker`] watched by a [`Waiter`]),
//! and what one loop measured.

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use ipc_types::ServiceId;
use runtime::clock::monotonic_ns;
use runtime::cycle::CycleStats;
use runtime::realtime::{self, RealtimeConfig};
use runtime::ticker::Ticker;
use runtime::waiter::{Waiter, Wake};

use super::super::{Percentiles, histogram_ns, record_ns};
use super::histogram::{HISTOGRAM_MAX_US, UsHistogram};
use super::report::LoopFigures;

/// One loop's histograms.
pub struct Measured {
    /// Lateness in whole µs.
    pub us: UsHistogram,
    /// Lateness at ns resolution.
    pub hdr: Histogram<u64>,
    /// Lateness when the waiter returned, before the tick was taken.
    pub woken: Histogram<u64>,
    /// Ticks skipped.
    pub missed: u64,
    /// Whether SCHED_FIFO was in effect.
    pub fifo: bool,
}

impl Measured {
    /// Empty histograms.
    pub fn new() -> Self {
        Self {
            us: UsHistogram::new(HISTOGRAM_MAX_US),
            hdr: histogram_ns(),
            woken: histogram_ns(),
            missed: 0,
            fifo: false,
        }
    }

    /// Adds the histograms of another round.
    pub fn add(&mut self, other: &Measured) -> Result<()> {
        self.us.merge(&other.us);
        self.hdr.add(&other.hdr).map_err(|e| anyhow!("{e:?}"))?;
        self.woken.add(&other.woken).map_err(|e| anyhow!("{e:?}"))?;
        self.missed += other.missed;
        self.fifo = other.fifo;
        Ok(())
    }

    /// The figures; `here`: measured in this process (HDR and missed ticks known).
    pub fn figures(&self, here: bool) -> LoopFigures {
        LoopFigures {
            lateness_us: self.us.percentiles(),
            lateness_hdr: here.then(|| Percentiles::of_ns(&self.hdr)),
            overflows: self.us.overflows,
            missed_ticks: here.then_some(self.missed),
        }
    }
}

const TICK: u64 = 1;

/// Our loop, as the lidar runs it, for `loops` wake-ups. `sleeping`: the
/// diagnostic variant, the same [`Ticker`] slept on with [`Ticker::wait`]
/// (`clock_nanosleep`, no epoll), as a loop without inputs could.
pub fn our_loop(
    period_ns: u64,
    loops: u64,
    priority: Option<u8>,
    sleeping: bool,
) -> Result<Measured> {
    std::thread::Builder::new()
        .name("jitter-ours".into())
        .spawn(move || -> Result<Measured> {
            let setup = realtime::apply(&RealtimeConfig {
                fifo_priority: priority,
                cpus: Vec::new(),
                lock_memory: true,
            });
            for warning in &setup.warnings {
                eprintln!("dodger bench: {warning}");
            }
            let mut stats = CycleStats::new(ServiceId::Lidar, period_ns);
            let mut ticker = Ticker::new(period_ns)?;
            let mut waiter = Waiter::new()?;
            waiter.watch(&ticker, TICK)?;
            let mut measured = Measured::new();
            measured.fifo = setup.fifo;
            let mut woken = 0;
            while woken < loops {
                let (tick, woke_ns) = if sleeping {
                    let tick = ticker.wait();
                    (tick, monotonic_ns())
                } else {
                    match waiter.wait()? {
                        Wake::Terminate => break,
                        Wake::Ready(TICK) => {
                            let woke_ns = monotonic_ns();
                            (ticker.take(), woke_ns)
                        }
                        Wake::Ready(_) => continue,
                    }
                };
                let Some((deadline, skipped)) = tick else {
                    continue;
                };
                // Against the tick it was waiting for, as cyclictest.
                let waited_for = deadline - skipped * period_ns;
                let cycle = stats.begin(waited_for);
                measured.us.record_ns(cycle.lateness_ns());
                record_ns(&mut measured.hdr, cycle.lateness_ns());
                record_ns(&mut measured.woken, woke_ns.saturating_sub(waited_for));
                measured.missed += skipped;
                woken += 1;
            }
            Ok(measured)
        })
        .context("cannot start our loop's thread")?
        .join()
        .map_err(|_| anyhow!("our loop's thread panicked"))?
}
