//! Moving or stationary (ALGORITHM.md section 1.6): a track's recent positions and
//! the test with hysteresis that classifies it.

use nalgebra::Point2;

use super::TrackingConfig;
use super::config::MAX_MOTION_WINDOW;

/// Positions a history holds: a full window spans one more position than scans.
const HISTORY_LEN: usize = MAX_MOTION_WINDOW as usize + 1;

/// The last positions of a track, one per scan, newest last.
#[derive(Debug, Clone)]
pub(super) struct MotionHistory {
    positions: [Point2<f64>; HISTORY_LEN],
    len: usize,
    /// Slot of the newest position.
    newest: usize,
}

impl MotionHistory {
    /// A history with no positions yet.
    pub(super) fn new() -> Self {
        Self {
            positions: [Point2::origin(); HISTORY_LEN],
            len: 0,
            newest: 0,
        }
    }

    /// Appends this scan's position, forgetting the oldest when full.
    pub(super) fn push(&mut self, position: Point2<f64>) {
        self.newest = (self.newest + 1) % HISTORY_LEN;
        self.positions[self.newest] = position;
        self.len = (self.len + 1).min(HISTORY_LEN);
    }

    /// Distance between the newest position and the one `window` scans
    /// earlier, m; `None` until the history spans that many scans.
    pub(super) fn displacement_m(&self, window: usize) -> Option<f64> {
        if window == 0 || window >= self.len {
            return None;
        }
        let oldest = (self.newest + HISTORY_LEN - window) % HISTORY_LEN;
        Some((self.positions[self.newest] - self.positions[oldest]).norm())
    }
}

/// Whether a track is moving now, given whether it was moving before.
///
/// A track becomes moving when its displacement over the window and its speed
/// estimate both exceed their thresholds, and it was `seen_whole` (with no
/// hidden end) over all of the window: the centre of a partly hidden object
/// slides with the shadow. It stays moving until both fall below
/// `motion_hysteresis` times their thresholds, so that one noisy input (a
/// finite-difference speed, a centre jumping between beams) cannot make it
/// flicker. A track whose window has not filled is stationary.
pub(super) fn is_moving(
    was_moving: bool,
    displacement_m: Option<f64>,
    speed_m_s: f64,
    seen_whole: bool,
    config: &TrackingConfig,
) -> bool {
    let Some(displacement_m) = displacement_m else {
        return false;
    };
    if was_moving {
        let h = config.motion_hysteresis;
        displacement_m >= h * config.motion_threshold_m || speed_m_s >= h * config.min_speed_m_s
    } else {
        seen_whole && displacement_m > config.motion_threshold_m && speed_m_s > config.min_speed_m_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_displacement_spans_exactly_the_window() {
        let mut history = MotionHistory::new();
        for k in 0..100 {
            history.push(Point2::new(k as f64, 0.0));
        }
        assert_eq!(history.displacement_m(10), Some(10.0));
        assert_eq!(
            history.displacement_m(MAX_MOTION_WINDOW as usize),
            Some(63.0)
        );
    }

    #[test]
    fn the_displacement_needs_a_full_window() {
        let mut history = MotionHistory::new();
        for k in 0..10 {
            history.push(Point2::new(k as f64, 0.0));
            assert_eq!(history.displacement_m(10), None);
        }
        history.push(Point2::new(10.0, 0.0));
        assert_eq!(history.displacement_m(10), Some(10.0));
    }

    #[test]
    fn a_track_needs_both_displacement_and_speed_to_start_moving() {
        let config = TrackingConfig::default();
        assert!(is_moving(false, Some(0.1), 0.2, true, &config));
        assert!(!is_moving(false, Some(0.1), 0.1, true, &config));
        assert!(!is_moving(false, Some(0.05), 0.2, true, &config));
        assert!(!is_moving(false, None, 1.0, true, &config));
    }

    #[test]
    fn a_partly_hidden_track_does_not_start_moving_but_stays_moving() {
        let config = TrackingConfig::default();
        assert!(!is_moving(false, Some(0.5), 1.0, false, &config));
        assert!(is_moving(true, Some(0.5), 1.0, false, &config));
    }

    #[test]
    fn a_moving_track_stops_only_below_both_lowered_thresholds() {
        let config = TrackingConfig::default();
        // Thresholds 0.08 m and 0.15 m/s, hysteresis 0.5.
        assert!(is_moving(true, Some(0.05), 0.0, true, &config));
        assert!(is_moving(true, Some(0.0), 0.1, true, &config));
        assert!(!is_moving(true, Some(0.03), 0.07, true, &config));
    }
}
