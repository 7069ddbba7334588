//! The one shape of every process's loop: a [`Stage`] says what wakes it
//! (an input's event, or a few inputs', a fixed-rate tick, a deadline, a
//! device's bytes) and
//! what it does on each; [`StageLoop::run`] owns the rest: the epoll
//! [`Waiter`], the [`Ticker`], the one [`Deadline`] timer (armed where the
//! stage asks, as an iceoryx2 listener with a deadline is, so a stage never
//! re-arms a timer by hand), the injected fault delay, cycle timing, and the
//! hand-off of each cycle's [`StageTiming`] to a [`CycleSink`] (the timing
//! topic and the systemd watchdog, [`super::health::Health`]).
//!
//! The lifecycle follows a robotics task's: the stage is built and checks
//! its settings before the loop (`new`), then the loop calls
//! [`Stage::on_input`], [`Stage::on_further_input`], [`Stage::on_tick`],
//! [`Stage::on_deadline`], [`Stage::on_device`] as the wake-ups come, and [`Stage::stop`] once on
//! the way out. A cycle is opened by the loop at every wake-up, timed from
//! the wake's own deadline (the tick's, the deadline's); an input handler
//! re-opens it at each message's publish time ([`Cx::begin`]), and a cycle
//! counts when the stage ends it ([`Cx::end`]), so bytes that complete no
//! scan or a wake-up with nothing to read are not cycles.
//!
//! Stage logic reads the time through [`Cx::now_ns`], a [`Clock`] the loop
//! is given, so it can be driven in a test with a
//! [`super::clock::ManualClock`] and a [`KeptCycles`] sink that keeps what
//! it is handed:
//!
//! ```
//! use runtime::clock::{Clock, ManualClock};
//! use runtime::cycle::CycleStats;
//! use runtime::stage::{Cx, KeptCycles};
//! use ipc_types::ServiceId;
//!
//! let clock = ManualClock::at(1_000);
//! let mut stats = CycleStats::new(ServiceId::Tracker, 50_000_000);
//! let mut kept = KeptCycles::default();
//! let mut cx = Cx::new(&clock, &mut stats, &mut kept);
//! cx.begin(400);
//! clock.advance(250);
//! cx.end(600, 0, (0, 0)).unwrap();
//! assert_eq!(kept.0[0].wake_lateness_ns, 600);
//! assert_eq!(kept.0[0].cycle_run_ns, 250);
//! ```

use std::os::fd::BorrowedFd;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use ipc_types::StageTiming;

use super::clock::Clock;
use super::cycle::{Cycle, CycleStats};
use super::ipc::BusError;
use super::ticker::{Deadline, Ticker, TickerError};
use super::waiter::{Waiter, WaiterError, Wake};

/// Token of the stage's input listener in the waiter.
const INPUT: u64 = 1;
/// Token of the loop's ticker.
const TICK: u64 = 2;
/// Token of the loop's deadline timer.
const DEADLINE: u64 = 3;
/// Token of the stage's device descriptor.
const DEVICE: u64 = 4;
/// Token of the stage's first further input; the others follow it.
const FURTHER_INPUT: u64 = 8;
/// Most further inputs a stage may be woken by ([`Stage::further_input`]).
pub const MAX_FURTHER_INPUTS: usize = 4;

/// Why the loop could not wait or hand a cycle on.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// The waiter failed.
    #[error(transparent)]
    Waiter(#[from] WaiterError),
    /// The ticker or the deadline timer failed.
    #[error(transparent)]
    Ticker(#[from] TickerError),
    /// A cycle's timing message could not be published.
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// Where finished cycles go: the timing topic and the systemd watchdog in
/// a process ([`super::health::Health`]), a list in a test.
pub trait CycleSink {
    /// Takes the timing message of a cycle that ended.
    fn finished(&mut self, timing: &StageTiming) -> Result<(), LoopError>;
}

/// A sink that keeps nothing: for a loop whose cycles nobody watches (the
/// monitor's own).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoSink;

impl CycleSink for NoSink {
    fn finished(&mut self, _timing: &StageTiming) -> Result<(), LoopError> {
        Ok(())
    }
}

/// A sink that keeps every timing message it is handed, in order: for
/// driving a stage's handlers in a unit test and reading its cycles after.
/// It grows with each cycle, so it is not for a process's loop.
#[derive(Debug, Default, Clone)]
pub struct KeptCycles(pub Vec<StageTiming>);

impl CycleSink for KeptCycles {
    fn finished(&mut self, timing: &StageTiming) -> Result<(), LoopError> {
        self.0.push(*timing);
        Ok(())
    }
}

/// A tick of the loop's fixed rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The tick's own deadline, monotonic ns (not the wake-up time).
    pub deadline_ns: u64,
    /// Earlier ticks skipped because the loop was late.
    pub missed: u64,
}

/// What a handler may do besides its own ports: read the clock, time and
/// end its cycle, count what the timing message counts.
pub struct Cx<'a> {
    clock: &'a dyn Clock,
    stats: &'a mut CycleStats,
    sink: &'a mut dyn CycleSink,
    cycle: Option<Cycle>,
    device_changed: bool,
}

impl<'a> Cx<'a> {
    /// A context reading `clock`, counting into `stats`, handing cycles to
    /// `sink`; no cycle open.
    pub fn new(
        clock: &'a dyn Clock,
        stats: &'a mut CycleStats,
        sink: &'a mut dyn CycleSink,
    ) -> Self {
        Self {
            clock,
            stats,
            sink,
            cycle: None,
            device_changed: false,
        }
    }

    /// Now, from the loop's clock, monotonic ns.
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// When the open cycle woke (now, if none is open), monotonic ns.
    pub fn woke_ns(&self) -> u64 {
        self.cycle.map_or_else(|| self.now_ns(), |c| c.woke_ns())
    }

    /// Opens a cycle now, late against `reference_ns` (its tick, or its
    /// input's publish time); replaces the one open.
    pub fn begin(&mut self, reference_ns: u64) {
        self.cycle = Some(self.stats.begin_at(self.clock.now_ns(), reference_ns));
    }

    /// The counters of the timing message (truncations, input gaps,
    /// watchdog stops, deadline misses, the output's publish stamp).
    pub fn stats(&mut self) -> &mut CycleStats {
        self.stats
    }

    /// Ends the open cycle and hands its timing message on:
    /// `input_latency_ns` is the input's receive time minus its publish
    /// time, `origin_latency_ns` the time since the originating scan (0
    /// when the cycle had none), `origin_scan` that scan's `(seq,
    /// time_ns)`. Without an open cycle it does nothing.
    pub fn end(
        &mut self,
        input_latency_ns: u64,
        origin_latency_ns: u64,
        origin_scan: (u64, u64),
    ) -> Result<(), LoopError> {
        let Some(cycle) = self.cycle.take() else {
            return Ok(());
        };
        let clock = self.clock;
        let timing = self.stats.end_at(
            || clock.now_ns(),
            cycle,
            input_latency_ns,
            origin_latency_ns,
            origin_scan,
        );
        self.sink.finished(&timing)
    }

    /// Says the stage's device descriptor changed (a reconnect): the loop
    /// watches [`Stage::device`] anew after the handler.
    pub fn device_changed(&mut self) {
        self.device_changed = true;
    }
}

/// A process's loop, as the runtime runs it. Every handler has a default
/// that does nothing, so a stage implements the wake-ups it declares.
pub trait Stage {
    /// What its handlers fail with.
    type Error: From<LoopError>;

    /// The listener of the input whose messages wake it, if any (other
    /// inputs are read when it wakes, or wake it too: [`Stage::further_input`]).
    fn input(&self) -> Option<&Listener<ipc::Service>> {
        None
    }

    /// The listener of a further input that wakes it on its own, `index`
    /// from 0 below [`MAX_FURTHER_INPUTS`], `None` past the last: for a
    /// stage that must answer two topics as their messages come (the
    /// bridge's obstacle lists and commands). Asked once, at start.
    fn further_input(&self, index: usize) -> Option<&Listener<ipc::Service>> {
        let _ = index;
        None
    }

    /// The period of its fixed-rate tick, ns, if it ticks.
    fn tick_period_ns(&self) -> Option<u64> {
        None
    }

    /// The descriptor of a device whose bytes wake it, if any.
    fn device(&self) -> Option<BorrowedFd<'_>> {
        None
    }

    /// When it must be woken if nothing else wakes it first, monotonic ns
    /// (an input's deadline, a command's expiry); asked after every wake-up.
    /// After [`Stage::on_deadline`] it must have moved on (or be `None`).
    fn next_deadline_ns(&self) -> Option<u64> {
        None
    }

    /// Its input's event came: read the messages, one cycle each.
    fn on_input(&mut self, cx: &mut Cx<'_>) -> Result<(), Self::Error> {
        let _ = cx;
        Ok(())
    }

    /// The event of its further input `index` came: read its messages.
    fn on_further_input(&mut self, index: usize, cx: &mut Cx<'_>) -> Result<(), Self::Error> {
        let _ = (index, cx);
        Ok(())
    }

    /// A tick came; a cycle is open from its deadline.
    fn on_tick(&mut self, tick: Tick, cx: &mut Cx<'_>) -> Result<(), Self::Error> {
        let _ = (tick, cx);
        Ok(())
    }

    /// [`Stage::next_deadline_ns`] passed at `deadline_ns`; a cycle is open
    /// from it.
    fn on_deadline(&mut self, deadline_ns: u64, cx: &mut Cx<'_>) -> Result<(), Self::Error> {
        let _ = (deadline_ns, cx);
        Ok(())
    }

    /// The device is readable (or hung up); a cycle is open from now.
    fn on_device(&mut self, cx: &mut Cx<'_>) -> Result<(), Self::Error> {
        let _ = cx;
        Ok(())
    }

    /// Whether it has nothing more to do (the loop then stops it and ends).
    fn finished(&self) -> bool {
        false
    }

    /// The loop ends (SIGINT, SIGTERM, or [`Stage::finished`]): leave the
    /// outputs safe.
    fn stop(&mut self, cx: &mut Cx<'_>) -> Result<(), Self::Error> {
        let _ = cx;
        Ok(())
    }
}

/// The loop's own parts: the waiter, the cycle counters, the fault delay.
pub struct StageLoop {
    waiter: Waiter,
    stats: CycleStats,
    injected_delay: Option<Duration>,
}

impl StageLoop {
    /// A loop counting into `stats`, sleeping `injected_delay` after each
    /// input or tick wake-up (a test's way to make a stage slow on purpose).
    /// SIGINT and SIGTERM must have been blocked
    /// ([`super::waiter::block_termination_signals`]).
    pub fn new(stats: CycleStats, injected_delay: Option<Duration>) -> Result<Self, LoopError> {
        Ok(Self {
            waiter: Waiter::new()?,
            stats,
            injected_delay,
        })
    }

    /// Runs `stage` until SIGINT, SIGTERM or [`Stage::finished`], then
    /// [`Stage::stop`]s it. No heap allocation per wake-up.
    pub fn run<S: Stage>(
        &mut self,
        stage: &mut S,
        clock: &dyn Clock,
        sink: &mut dyn CycleSink,
    ) -> Result<(), S::Error> {
        let mut ticker = match stage.tick_period_ns() {
            Some(period_ns) => Some(Ticker::new(period_ns).map_err(LoopError::from)?),
            None => None,
        };
        let mut deadline = Deadline::new().map_err(LoopError::from)?;
        if let Some(listener) = stage.input() {
            self.waiter
                .watch(listener, INPUT)
                .map_err(LoopError::from)?;
        }
        for index in 0..MAX_FURTHER_INPUTS {
            let Some(listener) = stage.further_input(index) else {
                break;
            };
            self.waiter
                .watch(listener, FURTHER_INPUT + index as u64)
                .map_err(LoopError::from)?;
        }
        if let Some(ticker) = &ticker {
            self.waiter.watch(ticker, TICK).map_err(LoopError::from)?;
        }
        self.waiter
            .watch(&deadline, DEADLINE)
            .map_err(LoopError::from)?;
        self.rewatch_device(stage)?;
        sync_deadline(stage, &mut deadline)?;

        loop {
            let wake = self.waiter.wait().map_err(LoopError::from)?;
            let mut cx = Cx::new(clock, &mut self.stats, sink);
            match wake {
                Wake::Terminate => {
                    stage.stop(&mut cx)?;
                    break;
                }
                Wake::Ready(INPUT) => {
                    delay(self.injected_delay);
                    stage.on_input(&mut cx)?;
                }
                Wake::Ready(TICK) => {
                    delay(self.injected_delay);
                    let Some((deadline_ns, missed)) = ticker.as_mut().and_then(Ticker::take) else {
                        continue;
                    };
                    cx.stats().missed_ticks(missed);
                    cx.begin(deadline_ns);
                    stage.on_tick(
                        Tick {
                            deadline_ns,
                            missed,
                        },
                        &mut cx,
                    )?;
                }
                Wake::Ready(DEADLINE) => {
                    let Some(missed_ns) = deadline.take() else {
                        continue;
                    };
                    cx.begin(missed_ns);
                    stage.on_deadline(missed_ns, &mut cx)?;
                }
                Wake::Ready(DEVICE) => {
                    let now_ns = cx.now_ns();
                    cx.begin(now_ns);
                    stage.on_device(&mut cx)?;
                }
                Wake::Ready(token)
                    if (FURTHER_INPUT..FURTHER_INPUT + MAX_FURTHER_INPUTS as u64)
                        .contains(&token) =>
                {
                    delay(self.injected_delay);
                    stage.on_further_input((token - FURTHER_INPUT) as usize, &mut cx)?;
                }
                Wake::Ready(_) => continue,
            }
            let device_changed = cx.device_changed;
            if device_changed {
                self.rewatch_device(stage)?;
            }
            sync_deadline(stage, &mut deadline)?;
            if stage.finished() {
                stage.stop(&mut Cx::new(clock, &mut self.stats, sink))?;
                break;
            }
        }
        Ok(())
    }

    /// Watches the stage's device descriptor (at start, and after it
    /// changed). The old one needs no unwatching: closing it took it out of
    /// the epoll; unwatching the number first guards against a
    /// registration left under it.
    fn rewatch_device<S: Stage>(&mut self, stage: &S) -> Result<(), LoopError> {
        if let Some(fd) = stage.device() {
            self.waiter.unwatch_fd(fd);
            self.waiter.watch_fd(fd, DEVICE)?;
        }
        Ok(())
    }
}

/// Arms the deadline timer where the stage wants it, if that moved.
fn sync_deadline<S: Stage>(stage: &S, deadline: &mut Deadline) -> Result<(), LoopError> {
    let wanted = stage.next_deadline_ns();
    if wanted != deadline.armed_for_ns() {
        match wanted {
            Some(at_ns) => deadline.arm(at_ns)?,
            None => deadline.disarm()?,
        }
    }
    Ok(())
}

fn delay(injected: Option<Duration>) {
    if let Some(delay) = injected {
        std::thread::sleep(delay);
    }
}

/// An input's deadline as a stage keeps it: due `overdue_periods` input
/// periods after the latest input, then once per period while none comes.
/// The period is the input's, learnt from the inputs where they carry it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputDeadline {
    overdue_periods: f64,
    period_ns: u64,
    due_ns: u64,
}

impl InputDeadline {
    /// A deadline for an input expected every `period_ns` (until the
    /// inputs say otherwise), overdue after `overdue_periods` periods,
    /// counted from `now_ns`.
    pub fn new(period_ns: u64, overdue_periods: f64, now_ns: u64) -> Self {
        let mut deadline = Self {
            overdue_periods,
            period_ns,
            due_ns: 0,
        };
        deadline.due_ns = now_ns + deadline.overdue_ns();
        deadline
    }

    /// The input's period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// How long after the latest input it is overdue, ns.
    pub fn overdue_ns(&self) -> u64 {
        (self.period_ns as f64 * self.overdue_periods) as u64
    }

    /// When it is due, monotonic ns.
    pub fn due_ns(&self) -> u64 {
        self.due_ns
    }

    /// Takes a period an input carries, s; one that is not finite and
    /// above 0 leaves the period as it was.
    pub fn learn_period_s(&mut self, period_s: f64) {
        if period_s.is_finite() && period_s > 0.0 {
            self.period_ns = super::clock::s_to_ns(period_s);
        }
    }

    /// An input was handled at `now_ns`: due again `overdue_ns` later.
    pub fn input_at(&mut self, now_ns: u64) {
        self.due_ns = now_ns + self.overdue_ns();
    }

    /// The deadline passed and was answered at `now_ns`: due again one
    /// period later, so a stale output goes out once per period.
    pub fn missed_at(&mut self, now_ns: u64) {
        self.due_ns = now_ns + self.period_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::ManualClock;
    use ipc_types::ServiceId;

    const MS: u64 = 1_000_000;

    #[test]
    fn an_input_deadline_is_overdue_periods_after_the_input_then_each_period() {
        let mut d = InputDeadline::new(50 * MS, 3.0, 0);
        assert_eq!(d.due_ns(), 150 * MS);
        d.input_at(40 * MS);
        assert_eq!(d.due_ns(), 190 * MS);
        d.missed_at(190 * MS);
        assert_eq!(d.due_ns(), 240 * MS);
    }

    #[test]
    fn an_input_deadline_learns_the_period_its_inputs_carry() {
        let mut d = InputDeadline::new(50 * MS, 3.0, 0);
        d.learn_period_s(0.1);
        d.input_at(0);
        assert_eq!(d.due_ns(), 300 * MS);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            d.learn_period_s(bad);
        }
        assert_eq!(d.period_ns(), 100 * MS);
    }

    #[test]
    fn a_cycle_counts_only_when_the_stage_ends_it() {
        let clock = ManualClock::at(10 * MS);
        let mut stats = CycleStats::new(ServiceId::Lidar, 5 * MS);
        let mut kept = KeptCycles::default();
        let mut cx = Cx::new(&clock, &mut stats, &mut kept);
        cx.begin(10 * MS);
        // A wake-up with nothing to do: no end, no cycle.
        cx.begin(10 * MS);
        clock.advance(7 * MS);
        cx.end(0, 0, (3, 4)).unwrap();
        cx.end(0, 0, (0, 0)).unwrap();
        assert_eq!(kept.0.len(), 1);
        let timing = kept.0[0];
        assert_eq!(timing.cycle, 1);
        assert_eq!(timing.cycle_run_ns, 7 * MS);
        assert_eq!(timing.overruns, 1);
        assert_eq!(timing.header.origin_scan_seq, 3);
    }

    #[test]
    fn a_cycle_that_published_ends_at_the_publish_stamp_on_the_injected_clock() {
        let clock = ManualClock::at(100);
        let mut stats = CycleStats::new(ServiceId::Tracker, MS);
        let mut kept = KeptCycles::default();
        let mut cx = Cx::new(&clock, &mut stats, &mut kept);
        cx.begin(90);
        cx.stats().output_published(130);
        clock.advance(1_000);
        cx.end(5, 6, (0, 0)).unwrap();
        assert_eq!(kept.0[0].cycle_run_ns, 30);
        assert_eq!(kept.0[0].wake_lateness_ns, 10);
        assert_eq!(kept.0[0].input_latency_ns, 5);
    }
}
