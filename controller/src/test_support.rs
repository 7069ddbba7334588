//! Builders shared by the unit tests of the modules that reason about
//! moving obstacles (supervisor, lane memory, crossing planner).

use ipc_types::{TRACK_CLASSIFIED, TRACK_MOVING, TRACK_SEEN, Track};

use crate::geometry::{Pose2, RobotState};

/// A classified moving track of radius 0.25 m at `(x, y)` m with velocity
/// `(vx, vy)` m/s, seen `age_scans` scans, predicted one 20 Hz scan ahead.
pub fn walker(x: f64, y: f64, vx: f64, vy: f64, age_scans: u32) -> Track {
    Track {
        x_m: x,
        y_m: y,
        vx_m_s: vx,
        vy_m_s: vy,
        radius_m: 0.25,
        age_scans,
        flags: TRACK_MOVING | TRACK_SEEN | TRACK_CLASSIFIED,
        predicted_x_m: x + vx * 0.05,
        predicted_y_m: y + vy * 0.05,
        ..Track::default()
    }
}

/// A robot at the origin facing +x, driving straight at `v` m/s.
pub fn robot_at_origin(v: f64) -> RobotState {
    RobotState {
        pose: Pose2::default(),
        v_m_s: v,
        omega_rad_s: 0.0,
    }
}
