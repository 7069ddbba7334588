//! The runtime's stage loop over real timers: ticks and deadlines reach the
//! stage's handlers as cycles, the loop ends when the stage is finished,
//! and a wake-up allocates nothing (counted with `allocation-counter`: a
//! run of many cycles allocates exactly what a run of few does, the
//! start-up's); a further input wakes its own handler.

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use ipc_types::{Odometry, ServiceId, StageTiming};
use runtime::clock::MonotonicClock;
use runtime::cycle::CycleStats;
use runtime::ipc::{Bus, TopicSubscriber};
use runtime::stage::{Cx, CycleSink, LoopError, Stage, StageLoop, Tick};

const MS: u64 = 1_000_000;

/// Ticks every millisecond; a deadline 2.5 ms after each deadline cycle.
struct Metronome {
    ticks: u64,
    deadlines: u64,
    stop_after_ticks: u64,
    next_deadline_ns: u64,
    stopped: bool,
}

impl Metronome {
    fn new(stop_after_ticks: u64) -> Self {
        Self {
            ticks: 0,
            deadlines: 0,
            stop_after_ticks,
            next_deadline_ns: runtime::clock::monotonic_ns() + 5 * MS / 2,
            stopped: false,
        }
    }
}

impl Stage for Metronome {
    type Error = LoopError;

    fn tick_period_ns(&self) -> Option<u64> {
        Some(MS)
    }

    fn next_deadline_ns(&self) -> Option<u64> {
        Some(self.next_deadline_ns)
    }

    fn on_tick(&mut self, _tick: Tick, cx: &mut Cx<'_>) -> Result<(), LoopError> {
        self.ticks += 1;
        cx.end(0, 0, (self.ticks, 0))
    }

    fn on_deadline(&mut self, deadline_ns: u64, cx: &mut Cx<'_>) -> Result<(), LoopError> {
        self.deadlines += 1;
        cx.stats().deadline_missed();
        self.next_deadline_ns = deadline_ns.max(cx.now_ns()) + 5 * MS / 2;
        cx.end(0, 0, (0, 0))
    }

    fn finished(&self) -> bool {
        self.ticks >= self.stop_after_ticks
    }

    fn stop(&mut self, _cx: &mut Cx<'_>) -> Result<(), LoopError> {
        self.stopped = true;
        Ok(())
    }
}

/// Keeps the newest timing message and a count, in place.
#[derive(Default)]
struct Latest {
    count: u64,
    latest: StageTiming,
}

impl CycleSink for Latest {
    fn finished(&mut self, timing: &StageTiming) -> Result<(), LoopError> {
        self.count += 1;
        self.latest = *timing;
        Ok(())
    }
}

fn run(ticks: u64) -> (Metronome, Latest) {
    let mut stage = Metronome::new(ticks);
    let mut sink = Latest::default();
    let mut stage_loop = StageLoop::new(CycleStats::new(ServiceId::Lidar, MS), None)
        .expect("a waiter on this machine");
    stage_loop
        .run(&mut stage, &MonotonicClock, &mut sink)
        .expect("the loop runs to the stage's end");
    (stage, sink)
}

#[test]
fn ticks_and_deadlines_are_cycles_until_the_stage_is_finished() {
    let (stage, sink) = run(40);
    assert_eq!(stage.ticks, 40);
    assert!(stage.stopped);
    assert!(stage.deadlines >= 5, "{} deadlines", stage.deadlines);
    assert_eq!(sink.count, stage.ticks + stage.deadlines);
    assert_eq!(sink.latest.cycle, sink.count);
    assert_eq!(sink.latest.deadline_misses, stage.deadlines);
}

#[test]
fn a_wake_up_of_the_stage_loop_allocates_nothing() {
    let one_box = allocation_counter::measure(|| drop(std::hint::black_box(Box::new(1u8))));
    assert_eq!(
        one_box.count_total, 1,
        "the counting allocator is installed"
    );
    let _ = run(5);
    let few = allocation_counter::measure(|| {
        let _ = run(5);
    });
    let mut cycles = 0;
    let many = allocation_counter::measure(|| {
        let (_, sink) = run(200);
        cycles = sink.count;
    });
    assert!(cycles >= 200);
    assert_eq!(
        many.count_total, few.count_total,
        "{} allocations in {cycles} cycles against {} in a short run",
        many.count_total, few.count_total
    );
}

/// Woken by an input and by a further input, each its own topic; finished
/// once it has read a message of each (or after a second of ticks, so a
/// wake-up that never comes fails the test instead of hanging it).
struct TwoInputs {
    first: TopicSubscriber<Odometry>,
    second: TopicSubscriber<Odometry>,
    /// The stamps read by each handler.
    read: [Option<u64>; 2],
    ticks: u64,
}

impl Stage for TwoInputs {
    type Error = LoopError;

    fn input(&self) -> Option<&Listener<ipc::Service>> {
        Some(self.first.listener())
    }

    fn further_input(&self, index: usize) -> Option<&Listener<ipc::Service>> {
        (index == 0).then(|| self.second.listener())
    }

    fn tick_period_ns(&self) -> Option<u64> {
        Some(MS)
    }

    fn on_input(&mut self, _cx: &mut Cx<'_>) -> Result<(), LoopError> {
        self.first.clear_events();
        while let Some(odometry) = self.first.receive()? {
            self.read[0] = Some(odometry.message().stamp_ns);
        }
        Ok(())
    }

    fn on_further_input(&mut self, index: usize, _cx: &mut Cx<'_>) -> Result<(), LoopError> {
        assert_eq!(index, 0, "the one further input declared");
        self.second.clear_events();
        while let Some(odometry) = self.second.receive()? {
            self.read[1] = Some(odometry.message().stamp_ns);
        }
        Ok(())
    }

    fn on_tick(&mut self, _tick: Tick, _cx: &mut Cx<'_>) -> Result<(), LoopError> {
        self.ticks += 1;
        Ok(())
    }

    fn finished(&self) -> bool {
        self.read.iter().all(Option::is_some) || self.ticks >= 1_000
    }
}

#[test]
fn a_further_input_wakes_its_own_handler() {
    let bus = Bus::open(
        &format!("stage-loop-further-{}", std::process::id()),
        "test",
    )
    .expect("shared memory on this machine");
    let mut stage = TwoInputs {
        first: bus.subscriber("first").expect("a subscriber"),
        second: bus.subscriber("second").expect("a subscriber"),
        read: [None; 2],
        ticks: 0,
    };
    let mut first = bus.publisher::<Odometry>("first").expect("a publisher");
    let mut second = bus.publisher::<Odometry>("second").expect("a publisher");
    first.publish(|o| o.stamp_ns = 7).expect("published");
    second.publish(|o| o.stamp_ns = 9).expect("published");
    let mut stage_loop = StageLoop::new(CycleStats::new(ServiceId::Lidar, MS), None)
        .expect("a waiter on this machine");
    stage_loop
        .run(&mut stage, &MonotonicClock, &mut runtime::stage::NoSink)
        .expect("the loop runs to the stage's end");
    assert_eq!(
        stage.read,
        [Some(7), Some(9)],
        "after {} ticks",
        stage.ticks
    );
}
