//! The loop of a stage woken by one input topic: the tracker (scans in,
//! obstacle lists out) and the fuzzy controller (obstacle lists in,
//! commands out) are this loop around their own [`InputDriven`] step.
//!
//! Per input it drains the odometry received since, runs the step straight
//! into a loaned output sample, publishes it, re-arms the input deadline and
//! finishes the cycle. An input overdue by `input_deadline_scans` input
//! periods makes it publish the step's stale output instead, once per
//! period, so the stages after it hold the robot.

use ipc_types::{Message, Odometry, topic};
use runtime::clock::monotonic_ns;
use runtime::ipc::Bus;
use runtime::ticker::Deadline;
use runtime::waiter::Wake;

use crate::LogDrops;
use crate::config::{Service, ServiceConfig};
use crate::stage::{StageError, StageRuntime};

const INPUT: u64 = 1;
const DEADLINE: u64 = 2;

/// What one input-driven stage does with its messages, without any I/O.
pub trait InputDriven {
    /// The message that wakes the stage.
    type Input: Message;
    /// The message it publishes, one per input (or per overdue period).
    type Output: Message;
    /// Which process this is (real-time settings, timing messages).
    const SERVICE: Service;
    /// The topic of [`InputDriven::Input`].
    const INPUT_TOPIC: &'static str;
    /// The topic of [`InputDriven::Output`].
    const OUTPUT_TOPIC: &'static str;

    /// Takes in an odometry sample received before the next input.
    fn push_odometry(&mut self, sample: &Odometry);
    /// Writes the output for `input` into `out` (every field but the
    /// publisher's); returns the beams and tracks truncated to fit messages.
    fn on_input(&mut self, input: &Self::Input, out: &mut Self::Output) -> u64;
    /// Writes the output that says the input is `overdue_ns` late.
    fn on_deadline(&mut self, overdue_ns: u64, out: &mut Self::Output);
    /// The period the input comes at, ns (learnt from the inputs where they
    /// carry it).
    fn input_period_ns(&self) -> u64;
    /// Subscribes to the stage's own further inputs on `bus`, which it
    /// drains itself in [`InputDriven::on_input`] (none by default).
    fn open_inputs(&mut self, _bus: &Bus) -> Result<(), StageError> {
        Ok(())
    }
}

/// Runs `stage` until SIGINT or SIGTERM.
pub fn run<S: InputDriven>(
    mut stage: S,
    config: &ServiceConfig,
    log_drops: LogDrops,
) -> Result<(), StageError> {
    let mut rt = StageRuntime::start(S::SERVICE, config, stage.input_period_ns(), log_drops)?;
    let mut inputs = rt.bus.subscriber::<S::Input>(S::INPUT_TOPIC)?;
    let mut odometry = rt.bus.subscriber::<Odometry>(topic::ODOM)?;
    let mut outputs = rt.bus.publisher::<S::Output>(S::OUTPUT_TOPIC)?;
    stage.open_inputs(&rt.bus)?;
    let mut deadline = Deadline::new()?;
    rt.waiter.watch(inputs.listener(), INPUT)?;
    rt.waiter.watch(&deadline, DEADLINE)?;
    let overdue_after =
        |period_ns: u64| (period_ns as f64 * config.timing.input_deadline_scans) as u64;
    deadline.arm(monotonic_ns() + overdue_after(stage.input_period_ns()))?;

    loop {
        match rt.waiter.wait()? {
            Wake::Terminate => break,
            Wake::Ready(INPUT) => {
                rt.injected_delay();
                inputs.clear_events();
                while let Some(input) = inputs.receive()? {
                    let message = input.message();
                    let cycle = rt.stats.begin(message.header().publish_time_ns);
                    while let Some(sample) = odometry.receive()? {
                        stage.push_odometry(sample.message());
                    }
                    let mut truncated = 0;
                    let published_ns =
                        outputs.publish(|out| truncated = stage.on_input(message, out))?;
                    rt.stats.output_published(published_ns);
                    rt.stats.truncated(truncated);
                    rt.stats.set_input_gaps(inputs.gaps() + odometry.gaps());
                    deadline.arm(monotonic_ns() + overdue_after(stage.input_period_ns()))?;
                    let origin = message.header().origin_scan_time_ns;
                    rt.finish_cycle(
                        cycle,
                        input.latency_ns(),
                        monotonic_ns().saturating_sub(origin),
                        (message.header().origin_scan_seq, origin),
                    )?;
                }
            }
            Wake::Ready(DEADLINE) => {
                let Some(missed) = deadline.take() else {
                    continue;
                };
                let cycle = rt.stats.begin(missed);
                rt.stats.deadline_missed();
                let overdue_ns = overdue_after(stage.input_period_ns());
                outputs.publish(|out| stage.on_deadline(overdue_ns, out))?;
                deadline.arm(monotonic_ns() + stage.input_period_ns())?;
                rt.finish_cycle(cycle, 0, 0, (0, 0))?;
            }
            Wake::Ready(_) => {}
        }
    }
    tracing::info!("stopping");
    Ok(())
}
