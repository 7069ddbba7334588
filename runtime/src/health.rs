//! What a stage tells the world about its health after each cycle: the
//! [`StageTiming`] message on the timing topic (the monitor's input), and
//! systemd's readiness and watchdog, fed from a helper thread for as long
//! as the loop keeps cycling.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use ipc_types::{StageTiming, topic};

use super::ipc::{Bus, BusError, TopicPublisher};
use super::stage::{CycleSink, LoopError};

/// The timing topic and the systemd watchdog of one stage process: the
/// [`CycleSink`] of its loop.
pub struct Health {
    timing: TopicPublisher<StageTiming>,
    heartbeat: Arc<AtomicU64>,
    log_drops: Option<Arc<AtomicU64>>,
    watchdog_stop: Arc<AtomicBool>,
    watchdog: Option<std::thread::JoinHandle<()>>,
}

impl Health {
    /// Opens the timing topic on `bus`, tells systemd the service is ready
    /// and starts feeding its watchdog if the unit has one. `log_drops` is
    /// the logging queue's count of dropped records, reported each cycle.
    pub fn start(bus: &Bus, log_drops: Option<Arc<AtomicU64>>) -> Result<Self, BusError> {
        let timing = bus.publisher::<StageTiming>(topic::TIMING)?;
        let heartbeat = Arc::new(AtomicU64::new(0));
        let watchdog_stop = Arc::new(AtomicBool::new(false));
        let watchdog = spawn_systemd_watchdog(Arc::clone(&heartbeat), Arc::clone(&watchdog_stop));
        Ok(Self {
            timing,
            heartbeat,
            log_drops,
            watchdog_stop,
            watchdog,
        })
    }
}

impl CycleSink for Health {
    fn finished(&mut self, timing: &StageTiming) -> Result<(), LoopError> {
        let log_drops = self
            .log_drops
            .as_ref()
            .map(|drops| drops.load(Ordering::Relaxed));
        self.timing.publish(|message| {
            let header = message.header;
            *message = *timing;
            if let Some(drops) = log_drops {
                message.log_drops = drops;
            }
            message.header.origin_scan_seq =
                header.origin_scan_seq.max(timing.header.origin_scan_seq);
        })?;
        self.heartbeat.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }
}

impl Drop for Health {
    fn drop(&mut self) {
        self.watchdog_stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.watchdog.take() {
            let _ = thread.join();
        }
    }
}

/// Tells systemd the service is ready, and, if the unit has a watchdog,
/// pings it from a helper thread for as long as the loop keeps cycling (so
/// the socket write happens off the loop thread). A loop that hangs stops
/// the pings and systemd restarts the service.
fn spawn_systemd_watchdog(
    heartbeat: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
) -> Option<std::thread::JoinHandle<()>> {
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);
    let interval = sd_notify::watchdog_enabled()? / 2;
    std::thread::Builder::new()
        .name("systemd-watchdog".into())
        .spawn(move || {
            let mut last = heartbeat.load(Ordering::Relaxed);
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(interval);
                let now = heartbeat.load(Ordering::Relaxed);
                if now != last {
                    let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
                    last = now;
                }
            }
        })
        .ok()
}
