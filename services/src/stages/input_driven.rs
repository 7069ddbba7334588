//! The [`Stage`] of a process woken by one input topic: the tracker (scans
//! in, obstacle lists out) and the fuzzy controller (obstacle lists in,
//! commands out) are this stage around their own [`InputDriven`] logic.
//!
//! Per input it drains the odometry received since, runs the logic straight
//! into a loaned output sample, publishes it and ends the cycle. Its input
//! deadline ([`InputDeadline`]) is `input_deadline_scans` input periods
//! after the latest input, the period learnt from what the inputs carry; an
//! overdue input makes it publish the logic's stale output instead, once
//! per period, so the stages after it hold the robot.

use ipc_types::{Message, Odometry, topic};
use runtime::clock::s_to_ns;
use runtime::ipc::{Bus, TopicPublisher, TopicSubscriber};
use runtime::stage::{Cx, InputDeadline, Stage};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;

use crate::config::{Service, ServiceConfig};
use crate::stage::{Ports, StageError};

/// The input period assumed until the first input says what it is, s (the
/// rate of most 2D lidars); it only sets when a set whose inputs have not
/// started yet first reports them stale.
const FIRST_INPUT_PERIOD_S: f64 = 0.05;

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

    /// The period the inputs come at, s, as `input` carries it (0 when it
    /// does not say).
    fn carried_period_s(input: &Self::Input) -> f64;
    /// Takes in an odometry sample received before the next input.
    fn push_odometry(&mut self, sample: &Odometry);
    /// Writes the output for `input`, handled at `now_ns` (the loop's
    /// clock, monotonic ns), into `out` (every field but the publisher's);
    /// returns the beams and tracks truncated to fit messages.
    fn on_input(&mut self, input: &Self::Input, now_ns: u64, out: &mut Self::Output) -> u64;
    /// Writes the output that says the input is `overdue_ns` late.
    fn on_deadline(&mut self, overdue_ns: u64, out: &mut Self::Output);
    /// Subscribes to the stage's own further inputs on `bus`, which it
    /// drains itself in [`InputDriven::on_input`] (none by default).
    fn open_inputs(&mut self, _bus: &Bus) -> Result<(), StageError> {
        Ok(())
    }
}

/// The topics of an input-driven stage: its input and odometry in, its
/// output out.
pub fn ports<L: InputDriven>() -> Ports {
    Ports {
        subscribes: vec![L::INPUT_TOPIC, topic::ODOM],
        publishes: vec![L::OUTPUT_TOPIC],
    }
}

/// An [`InputDriven`] logic with its ports and input deadline.
pub struct InputStage<L: InputDriven> {
    logic: L,
    inputs: TopicSubscriber<L::Input>,
    odometry: TopicSubscriber<Odometry>,
    outputs: TopicPublisher<L::Output>,
    deadline: InputDeadline,
}

impl<L: InputDriven> InputStage<L> {
    /// Opens the ports of `logic` on `bus`; its first input is due
    /// `input_deadline_scans` assumed periods after `now_ns`.
    pub fn new(
        logic: L,
        bus: &Bus,
        config: &ServiceConfig,
        now_ns: u64,
    ) -> Result<Self, StageError> {
        let mut logic = logic;
        logic.open_inputs(bus)?;
        Ok(Self {
            logic,
            inputs: bus.subscriber(L::INPUT_TOPIC)?,
            odometry: bus.subscriber(topic::ODOM)?,
            outputs: bus.publisher(L::OUTPUT_TOPIC)?,
            deadline: InputDeadline::new(
                s_to_ns(FIRST_INPUT_PERIOD_S),
                config.timing.input_deadline_scans,
                now_ns,
            ),
        })
    }

    /// The input's deadline as it stands.
    pub fn deadline(&self) -> &InputDeadline {
        &self.deadline
    }
}

impl<L: InputDriven> Stage for InputStage<L> {
    type Error = StageError;

    fn input(&self) -> Option<&Listener<ipc::Service>> {
        Some(self.inputs.listener())
    }

    fn next_deadline_ns(&self) -> Option<u64> {
        Some(self.deadline.due_ns())
    }

    fn on_input(&mut self, cx: &mut Cx<'_>) -> Result<(), StageError> {
        self.inputs.clear_events();
        while let Some(input) = self.inputs.receive()? {
            let message = input.message();
            cx.begin(message.header().publish_time_ns);
            while let Some(sample) = self.odometry.receive()? {
                self.logic.push_odometry(sample.message());
            }
            let mut truncated = 0;
            let logic = &mut self.logic;
            let now_ns = cx.now_ns();
            let published_ns = self
                .outputs
                .publish(|out| truncated = logic.on_input(message, now_ns, out))?;
            cx.stats().output_published(published_ns);
            cx.stats().truncated(truncated);
            cx.stats()
                .set_input_gaps(self.inputs.gaps() + self.odometry.gaps());
            self.deadline.learn_period_s(L::carried_period_s(message));
            self.deadline.input_at(cx.now_ns());
            let origin = message.header().origin_scan_time_ns;
            let origin_latency_ns = cx.now_ns().saturating_sub(origin);
            cx.end(
                input.latency_ns(),
                origin_latency_ns,
                (message.header().origin_scan_seq, origin),
            )?;
        }
        Ok(())
    }

    fn on_deadline(&mut self, _deadline_ns: u64, cx: &mut Cx<'_>) -> Result<(), StageError> {
        cx.stats().deadline_missed();
        let overdue_ns = self.deadline.overdue_ns();
        let logic = &mut self.logic;
        self.outputs
            .publish(|out| logic.on_deadline(overdue_ns, out))?;
        self.deadline.missed_at(cx.now_ns());
        cx.end(0, 0, (0, 0))?;
        Ok(())
    }
}

/// Runs `logic` as its process until SIGINT or SIGTERM.
pub fn run<L: InputDriven>(
    logic: L,
    config: &ServiceConfig,
    log_drops: crate::LogDrops,
) -> Result<(), StageError> {
    let mut rt = crate::stage::StageRuntime::start(L::SERVICE, config, log_drops)?;
    let mut stage = InputStage::new(logic, &rt.bus, config, runtime::clock::monotonic_ns())?;
    let period_ns = stage.deadline().period_ns();
    rt.run(&mut stage, period_ns)
}
