//! What the bridge turns into what, without any I/O: obstacle lists into
//! RViz markers, commands into the speed decision's JSON, ROS paths and
//! goals into routes, the monitor's report into diagnostics. Each is a
//! plain function of its inputs, so the bridge's loop only moves messages.

use ipc_types::{
    CommandStatus, MAX_ROUTE_WAYPOINTS, MotionState, RouteUpdate, TRACK_MAJOR, TrackedObstacles,
    VelocityCommand,
};
use ros2_link::msgs::diagnostic::{self, DiagnosticArray, DiagnosticStatus, KeyValue};
use ros2_link::msgs::geometry::{Point, Pose, PoseStamped, Quaternion, Vector3};
use ros2_link::msgs::nav::Path;
use ros2_link::msgs::std_msgs::{ColorRgba, Header, Time};
use ros2_link::msgs::visualization::{self as viz, Marker, MarkerArray};
use serde::Serialize;

/// The markers' namespace of the track discs (id: the track's id).
pub const TRACKS_NS: &str = "dodger_tracks";
/// The markers' namespace of the velocity arrows (id: the track's id).
pub const VELOCITY_NS: &str = "dodger_velocity";
/// Height of a track's disc, m.
const DISC_HEIGHT_M: f64 = 0.1;
/// An arrow shows where the track will be this far ahead, s.
const ARROW_HORIZON_S: f64 = 1.0;
/// Tracks slower than this get no arrow, m/s.
const ARROW_MIN_SPEED_M_S: f64 = 0.05;

/// The ROS time of the monotonic instant `then_ns`, given one instant
/// read on both clocks (`now_ns` monotonic, `system_now_ns` since the
/// Unix epoch): ROS stamps are system time.
pub fn ros_time(then_ns: u64, now_ns: u64, system_now_ns: u64) -> Time {
    Time::from_ns(system_now_ns.saturating_sub(now_ns.saturating_sub(then_ns)))
}

fn color(state: MotionState, major: bool) -> ColorRgba {
    let (r, g, b, a) = if major {
        (1.0, 0.1, 0.1, 0.9)
    } else {
        match state {
            MotionState::Moving => (1.0, 0.6, 0.0, 0.7),
            MotionState::Stopped => (0.9, 0.9, 0.2, 0.6),
            MotionState::Static => (0.5, 0.5, 0.5, 0.5),
        }
    };
    ColorRgba { r, g, b, a }
}

/// The markers of `list` in `frame_id` at `stamp`: first a DELETEALL (so
/// the tracks that ended disappear), then per track a disc (a cylinder of
/// its radius; grey static, yellow stopped, orange moving, red the major
/// obstacle, a little larger) in [`TRACKS_NS`], and for a track that moves
/// an arrow to where it will be in a second, in [`VELOCITY_NS`].
pub fn track_markers(list: &TrackedObstacles, frame_id: &str, stamp: Time) -> MarkerArray {
    let header = Header {
        stamp,
        frame_id: frame_id.to_string(),
    };
    let mut markers = vec![Marker {
        header: header.clone(),
        action: viz::DELETE_ALL,
        ..Marker::default()
    }];
    for track in list.tracks() {
        let major = track.flags & TRACK_MAJOR != 0;
        let state = MotionState::from_u32(track.state);
        let diameter = 2.0 * track.radius_m.max(0.05) * if major { 1.2 } else { 1.0 };
        let id = track.id as i32;
        markers.push(Marker {
            header: header.clone(),
            ns: TRACKS_NS.into(),
            id,
            marker_type: viz::CYLINDER,
            action: viz::ADD,
            pose: Pose {
                position: Point {
                    x: track.x_m,
                    y: track.y_m,
                    z: 0.5 * DISC_HEIGHT_M,
                },
                orientation: Quaternion::default(),
            },
            scale: Vector3 {
                x: diameter,
                y: diameter,
                z: DISC_HEIGHT_M,
            },
            color: color(state, major),
            ..Marker::default()
        });
        let speed = track.vx_m_s.hypot(track.vy_m_s);
        if speed >= ARROW_MIN_SPEED_M_S && speed.is_finite() {
            let tail = Point {
                x: track.x_m,
                y: track.y_m,
                z: DISC_HEIGHT_M,
            };
            let head = Point {
                x: track.x_m + track.vx_m_s * ARROW_HORIZON_S,
                y: track.y_m + track.vy_m_s * ARROW_HORIZON_S,
                z: DISC_HEIGHT_M,
            };
            markers.push(Marker {
                header: header.clone(),
                ns: VELOCITY_NS.into(),
                id,
                marker_type: viz::ARROW,
                action: viz::ADD,
                pose: Pose::default(),
                // Shaft diameter, head diameter, head length.
                scale: Vector3 {
                    x: 0.05,
                    y: 0.1,
                    z: 0.1,
                },
                color: color(state, major),
                points: vec![tail, head],
                ..Marker::default()
            });
        }
    }
    MarkerArray { markers }
}

/// The speed decision of one command, as the bridge publishes it in a
/// `std_msgs/String` (a JSON object; speeds m/s, `null` for no cap).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpeedDecision {
    /// The command's scan.
    pub scan_seq: u64,
    /// The command's status, snake case (`drive`, `stale_perception`, ...).
    pub status: &'static str,
    /// Why the robot goes at the speed it does: `fuzzy` (the law's speed),
    /// `supervisor` (the cap is lower), `stopped: <status>` when holding.
    pub reason: String,
    /// The fuzzy controller's defuzzified output (paper units, 0 to 7).
    pub fuzzy_output: f64,
    /// The fuzzy law's speed.
    pub v_fuzzy_m_s: f64,
    /// The supervisor's cap; `None` (JSON `null`) when there is none.
    pub v_cap_m_s: Option<f64>,
    /// The speed commanded.
    pub v_m_s: f64,
    /// Major obstacle's distance, mm.
    pub distance_mm: f64,
    /// Major obstacle's closing speed, mm/s.
    pub closing_mm_s: f64,
}

fn status_name(status: CommandStatus) -> &'static str {
    match status {
        CommandStatus::Drive => "drive",
        CommandStatus::GoalReached => "goal_reached",
        CommandStatus::StalePerception => "stale_perception",
        CommandStatus::StaleOdometry => "stale_odometry",
        CommandStatus::Blocked => "blocked",
        CommandStatus::Fault => "fault",
        CommandStatus::SensorBlocked => "sensor_blocked",
        CommandStatus::StaleRequest => "stale_request",
    }
}

/// The decision `command` carries.
pub fn speed_decision(command: &VelocityCommand) -> SpeedDecision {
    let status = command.command_status();
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let reason = match status {
        CommandStatus::Drive if command.capped != 0 => "supervisor".to_string(),
        CommandStatus::Drive => "fuzzy".to_string(),
        other => format!("stopped: {}", status_name(other)),
    };
    SpeedDecision {
        scan_seq: command.header.origin_scan_seq,
        status: status_name(status),
        reason,
        fuzzy_output: finite(command.fuzzy_output),
        v_fuzzy_m_s: finite(command.v_fuzzy_m_s),
        v_cap_m_s: command.v_cap_m_s.is_finite().then_some(command.v_cap_m_s),
        v_m_s: finite(command.v_wmr_m_s),
        distance_mm: finite(command.distance_mm),
        closing_mm_s: finite(command.closing_mm_s),
    }
}

/// Why a ROS path or goal cannot become a route.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteRejection {
    /// It is in another frame than the bridge's.
    #[error("frame {got:?}, not {want:?}")]
    WrongFrame {
        /// The message's frame.
        got: String,
        /// The bridge's frame.
        want: String,
    },
    /// A path with no poses.
    #[error("no poses")]
    Empty,
    /// A position that is not finite.
    #[error("a position that is not finite")]
    NotFinite,
}

fn check_frame(frame: &str, want: &str) -> Result<(), RouteRejection> {
    // ROS 2 frame ids carry no leading slash; tolerate one.
    if frame.trim_start_matches('/') == want.trim_start_matches('/') {
        Ok(())
    } else {
        Err(RouteRejection::WrongFrame {
            got: frame.to_string(),
            want: want.to_string(),
        })
    }
}

fn position(pose: &PoseStamped) -> Result<[f64; 2], RouteRejection> {
    let p = pose.pose.position;
    if p.x.is_finite() && p.y.is_finite() {
        Ok([p.x, p.y])
    } else {
        Err(RouteRejection::NotFinite)
    }
}

/// `path` (in `frame_id`; each pose's own header is ignored, as Nav2 sets
/// them alike) as a route into `out`: the poses thinned evenly to at most
/// [`MAX_ROUTE_WAYPOINTS`], the first and the last (the goal) always kept.
pub fn route_from_path(
    path: &Path,
    frame_id: &str,
    out: &mut RouteUpdate,
) -> Result<(), RouteRejection> {
    check_frame(&path.header.frame_id, frame_id)?;
    let n = path.poses.len();
    if n == 0 {
        return Err(RouteRejection::Empty);
    }
    let kept = n.min(MAX_ROUTE_WAYPOINTS);
    for (slot, waypoint) in out.waypoints_m.iter_mut().take(kept).enumerate() {
        // Even picks over the poses, the last slot on the last pose.
        let index = if kept == 1 {
            n - 1
        } else {
            slot * (n - 1) / (kept - 1)
        };
        *waypoint = position(&path.poses[index])?;
    }
    out.waypoint_count = kept as u32;
    out.thinned = (n - kept) as u32;
    Ok(())
}

/// A single goal pose (in `frame_id`) as a route of one waypoint into `out`.
pub fn route_from_goal(
    goal: &PoseStamped,
    frame_id: &str,
    out: &mut RouteUpdate,
) -> Result<(), RouteRejection> {
    check_frame(&goal.header.frame_id, frame_id)?;
    out.waypoints_m[0] = position(goal)?;
    out.waypoint_count = 1;
    out.thinned = 0;
    Ok(())
}

/// The monitor's report as diagnostics at `stamp`: one status per
/// histogram row (`dodger: <name> <measure>`, its count and percentiles in
/// µs) and one per service's counters (WARN once it has missed a deadline,
/// overrun, or stopped on its watchdog).
pub fn diagnostics(report: &monitor::Report, stamp: Time, hardware_id: &str) -> DiagnosticArray {
    let value = |key: &str, v: String| KeyValue {
        key: key.to_string(),
        value: v,
    };
    let mut status: Vec<DiagnosticStatus> = report
        .rows
        .iter()
        .map(|row| DiagnosticStatus {
            level: diagnostic::OK,
            name: format!("dodger: {} {}", row.name, row.measure.label()),
            message: format!("p99 {:.1} us over {} samples", row.p99_us, row.count),
            hardware_id: hardware_id.to_string(),
            values: vec![
                value("count", row.count.to_string()),
                value("p50_us", format!("{:.1}", row.p50_us)),
                value("p90_us", format!("{:.1}", row.p90_us)),
                value("p99_us", format!("{:.1}", row.p99_us)),
                value("p99.9_us", format!("{:.1}", row.p999_us)),
                value("max_us", format!("{:.1}", row.max_us)),
                value("mean_us", format!("{:.1}", row.mean_us)),
            ],
        })
        .collect();
    for (service, c) in &report.counters {
        let faults = c.deadline_misses + c.overruns + c.watchdog_stops;
        status.push(DiagnosticStatus {
            level: if faults > 0 {
                diagnostic::WARN
            } else {
                diagnostic::OK
            },
            name: format!("dodger: {service}"),
            message: format!(
                "{} cycles, {} deadline misses, {} overruns, {} watchdog stops, {} restarts",
                c.cycles, c.deadline_misses, c.overruns, c.watchdog_stops, c.restarts
            ),
            hardware_id: hardware_id.to_string(),
            values: vec![
                value("cycles", c.cycles.to_string()),
                value("deadline_misses", c.deadline_misses.to_string()),
                value("overruns", c.overruns.to_string()),
                value("watchdog_stops", c.watchdog_stops.to_string()),
                value("truncations", c.truncations.to_string()),
                value("input_gaps", c.input_gaps.to_string()),
                value("restarts", c.restarts.to_string()),
            ],
        });
    }
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::{Track, Zeroable};

    fn list(tracks: &[(u32, f64, f64, bool)]) -> Box<TrackedObstacles> {
        let mut list = Box::new(TrackedObstacles::zeroed());
        for (slot, &(id, vx, vy, major)) in list.tracks.iter_mut().zip(tracks) {
            *slot = Track {
                id,
                x_m: id as f64,
                y_m: 1.0,
                vx_m_s: vx,
                vy_m_s: vy,
                radius_m: 0.25,
                flags: if major { TRACK_MAJOR } else { 0 },
                state: if vx != 0.0 || vy != 0.0 { 2 } else { 0 },
                ..Track::zeroed()
            };
        }
        list.track_count = tracks.len() as u32;
        list
    }

    #[test]
    fn every_track_is_a_disc_and_every_mover_has_an_arrow() {
        let list = list(&[
            (4, 0.0, 0.5, true),
            (9, 0.0, 0.0, false),
            (12, 0.3, 0.0, false),
        ]);
        let markers = track_markers(&list, "odom", Time::default()).markers;
        assert_eq!(markers[0].action, viz::DELETE_ALL);
        let discs: Vec<i32> = markers
            .iter()
            .filter(|m| m.ns == TRACKS_NS)
            .map(|m| m.id)
            .collect();
        let arrows: Vec<i32> = markers
            .iter()
            .filter(|m| m.ns == VELOCITY_NS)
            .map(|m| m.id)
            .collect();
        assert_eq!(discs, vec![4, 9, 12]);
        assert_eq!(arrows, vec![4, 12]);
        let major = &markers[1];
        assert_eq!((major.color.r, major.color.g), (1.0, 0.1));
        assert!(major.scale.x > markers[2].scale.x);
        let arrow = markers.iter().find(|m| m.ns == VELOCITY_NS).expect("arrow");
        assert_eq!(arrow.points[1].y, 1.5);
        assert!(markers.iter().all(|m| m.header.frame_id == "odom"));
    }

    #[test]
    fn a_long_path_is_thinned_keeping_its_ends() {
        let pose = |x: f64| PoseStamped {
            pose: Pose {
                position: Point { x, y: -x, z: 0.0 },
                ..Pose::default()
            },
            ..PoseStamped::default()
        };
        let path = Path {
            header: Header {
                frame_id: "odom".into(),
                ..Header::default()
            },
            poses: (0..500).map(|i| pose(i as f64 * 0.01)).collect(),
        };
        let mut route = RouteUpdate::zeroed();
        route_from_path(&path, "odom", &mut route).expect("a route");
        assert_eq!(route.waypoint_count as usize, MAX_ROUTE_WAYPOINTS);
        assert_eq!(route.thinned as usize, 500 - MAX_ROUTE_WAYPOINTS);
        assert_eq!(route.waypoints()[0], [0.0, 0.0]);
        assert_eq!(route.waypoints()[MAX_ROUTE_WAYPOINTS - 1], [4.99, -4.99]);
        let xs: Vec<f64> = route.waypoints().iter().map(|w| w[0]).collect();
        assert!(xs.windows(2).all(|w| w[1] > w[0]), "in order");
    }

    #[test]
    fn a_path_or_goal_in_another_frame_empty_or_nan_is_refused() {
        let mut route = RouteUpdate::zeroed();
        let mut goal = PoseStamped {
            header: Header {
                frame_id: "map".into(),
                ..Header::default()
            },
            ..PoseStamped::default()
        };
        assert!(matches!(
            route_from_goal(&goal, "odom", &mut route),
            Err(RouteRejection::WrongFrame { .. })
        ));
        goal.header.frame_id = "odom".into();
        goal.pose.position.x = f64::NAN;
        assert_eq!(
            route_from_goal(&goal, "odom", &mut route),
            Err(RouteRejection::NotFinite)
        );
        goal.pose.position.x = 2.0;
        route_from_goal(&goal, "/odom", &mut route).expect("a goal");
        assert_eq!(route.waypoints(), &[[2.0, 0.0]]);
        let empty = Path {
            header: goal.header.clone(),
            poses: vec![],
        };
        assert_eq!(
            route_from_path(&empty, "odom", &mut route),
            Err(RouteRejection::Empty)
        );
    }

    #[test]
    fn the_decision_says_who_set_the_speed() {
        let mut command = VelocityCommand::zeroed();
        command.status = CommandStatus::Drive as u32;
        command.v_fuzzy_m_s = 0.7;
        command.v_cap_m_s = f64::INFINITY;
        command.v_wmr_m_s = 0.7;
        let d = speed_decision(&command);
        assert_eq!(
            (d.status, d.reason.as_str(), d.v_cap_m_s),
            ("drive", "fuzzy", None)
        );
        command.capped = 1;
        command.v_cap_m_s = 0.2;
        assert_eq!(speed_decision(&command).reason, "supervisor");
        command.status = CommandStatus::StalePerception as u32;
        let d = speed_decision(&command);
        assert_eq!(d.reason, "stopped: stale_perception");
        let json = serde_json::to_string(&d).expect("json");
        assert!(json.contains("\"v_cap_m_s\":0.2"), "{json}");
    }

    #[test]
    fn a_monotonic_instant_maps_to_system_time_by_its_age() {
        let t = ros_time(900, 1_000, 5_000_000_000);
        assert_eq!(t.to_ns(), Some(5_000_000_000 - 100));
    }
}
