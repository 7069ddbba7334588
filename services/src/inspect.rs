//! Looking into a running set: `dodger topics` (each topic with its
//! publishers, subscribers and measured rate) and `dodger echo TOPIC`
//! (messages as JSON lines, as `ros2 topic echo` prints them).

use std::io::Write;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    ActuatorState, CommandStatus, Header, LaserScan, Message, Odometry, PerceptionStatus,
    PlannerRequest, RouteUpdate, SimStatus, StageTiming, StopReason, TargetKind, TrackedObstacles,
    VelocityCommand, topic,
};
use serde_json::{Value, json};

use runtime::ipc::{Bus, BusError};
use runtime::waiter::Termination;

/// What `dodger topics` prints for one topic.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Message type.
    pub message: &'static str,
    /// Whether the service exists (some process created it).
    pub exists: bool,
    /// Publishers connected.
    pub publishers: usize,
    /// Subscribers connected (not counting the inspecting one).
    pub subscribers: usize,
    /// Messages per second received while sampling.
    pub rate_hz: f64,
}

/// Why an inspection failed.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    /// The topic is not one of ours.
    #[error("unknown topic `{0}`: one of scan, odom, obstacles, cmd, actuator, timing, sim/status")]
    UnknownTopic(String),
    /// Shared memory failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Writing the output failed.
    #[error("cannot write: {0}")]
    Output(#[from] std::io::Error),
    /// The signal watch could not be set up.
    #[error(transparent)]
    Signals(#[from] runtime::waiter::WaiterError),
}

/// Counts of a service's ports, without creating the service.
fn port_counts<T: Message>(bus: &Bus, topic_name: &str) -> Option<(usize, usize)> {
    let name = ServiceName::new(&bus.service_name(topic_name)).ok()?;
    let service = bus
        .node()
        .service_builder(&name)
        .publish_subscribe::<T>()
        .open()
        .ok()?;
    let dynamic = service.dynamic_config();
    Some((
        dynamic.number_of_publishers(),
        dynamic.number_of_subscribers(),
    ))
}

fn sample_rate<T: Message>(bus: &Bus, topic_name: &str, sample: Duration) -> Result<f64, BusError> {
    let mut subscriber = bus.subscriber::<T>(topic_name)?;
    let started = Instant::now();
    let mut count = 0u64;
    while started.elapsed() < sample {
        while subscriber.receive()?.is_some() {
            count += 1;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(count as f64 / sample.as_secs_f64())
}

fn info<T: Message>(
    bus: &Bus,
    topic_name: &str,
    message: &'static str,
    sample: Duration,
) -> Result<TopicInfo, BusError> {
    let Some((publishers, subscribers)) = port_counts::<T>(bus, topic_name) else {
        return Ok(TopicInfo {
            topic: topic_name.to_string(),
            message,
            exists: false,
            publishers: 0,
            subscribers: 0,
            rate_hz: 0.0,
        });
    };
    let rate_hz = if publishers > 0 {
        sample_rate::<T>(bus, topic_name, sample)?
    } else {
        0.0
    };
    Ok(TopicInfo {
        topic: topic_name.to_string(),
        message,
        exists: true,
        publishers,
        subscribers,
        rate_hz,
    })
}

/// Every topic of the set `prefix`, each sampled for `sample` to measure its rate.
pub fn topics(prefix: &str, sample: Duration) -> Result<Vec<TopicInfo>, InspectError> {
    let bus = Bus::open(prefix, "inspect")?;
    Ok(vec![
        info::<LaserScan>(&bus, topic::SCAN, "LaserScan", sample)?,
        info::<Odometry>(&bus, topic::ODOM, "Odometry", sample)?,
        info::<TrackedObstacles>(&bus, topic::OBSTACLES, "TrackedObstacles", sample)?,
        info::<VelocityCommand>(&bus, topic::CMD, "VelocityCommand", sample)?,
        info::<ActuatorState>(&bus, topic::ACTUATOR, "ActuatorState", sample)?,
        info::<StageTiming>(&bus, topic::TIMING, "StageTiming", sample)?,
        info::<SimStatus>(&bus, topic::SIM_STATUS, "SimStatus", sample)?,
        info::<PlannerRequest>(&bus, topic::CMD_IN, "PlannerRequest", sample)?,
        info::<RouteUpdate>(&bus, topic::ROUTE, "RouteUpdate", sample)?,
    ])
}

/// Prints messages of `topic_name` as JSON lines until `count` were printed
/// (forever if none) or `limit` passed.
pub fn echo(
    prefix: &str,
    topic_name: &str,
    count: Option<u64>,
    limit: Option<Duration>,
    out: &mut impl Write,
) -> Result<u64, InspectError> {
    let bus = Bus::open(prefix, "echo")?;
    match topic_name {
        topic::SCAN => echo_as::<LaserScan>(&bus, topic_name, count, limit, out, scan_json),
        topic::ODOM => echo_as::<Odometry>(&bus, topic_name, count, limit, out, odometry_json),
        topic::OBSTACLES => {
            echo_as::<TrackedObstacles>(&bus, topic_name, count, limit, out, obstacles_json)
        }
        topic::CMD => echo_as::<VelocityCommand>(&bus, topic_name, count, limit, out, command_json),
        topic::ACTUATOR => {
            echo_as::<ActuatorState>(&bus, topic_name, count, limit, out, actuator_json)
        }
        topic::TIMING => echo_as::<StageTiming>(&bus, topic_name, count, limit, out, timing_json),
        topic::SIM_STATUS => echo_as::<SimStatus>(&bus, topic_name, count, limit, out, status_json),
        topic::CMD_IN => {
            echo_as::<PlannerRequest>(&bus, topic_name, count, limit, out, request_json)
        }
        topic::ROUTE => echo_as::<RouteUpdate>(&bus, topic_name, count, limit, out, route_json),
        other => Err(InspectError::UnknownTopic(other.to_string())),
    }
}

fn echo_as<T: Message>(
    bus: &Bus,
    topic_name: &str,
    count: Option<u64>,
    limit: Option<Duration>,
    out: &mut impl Write,
    to_json: fn(&T) -> Value,
) -> Result<u64, InspectError> {
    let mut subscriber = bus.subscriber::<T>(topic_name)?;
    let started = Instant::now();
    let mut printed = 0;
    let mut termination = Termination::new()?;
    loop {
        if termination.requested() {
            return Ok(printed);
        }
        while let Some(message) = subscriber.receive()? {
            writeln!(out, "{}", to_json(message.message()))?;
            out.flush()?;
            printed += 1;
            if count.is_some_and(|c| printed >= c) {
                return Ok(printed);
            }
        }
        if limit.is_some_and(|l| started.elapsed() >= l) {
            return Ok(printed);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Finite numbers as JSON numbers, others as strings ("inf", "NaN"), which
/// JSON has no number for.
fn number(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        json!(v.to_string())
    }
}

fn header_json(h: &Header) -> Value {
    json!({
        "seq": h.seq,
        "origin_scan_seq": h.origin_scan_seq,
        "origin_scan_time_ns": h.origin_scan_time_ns,
        "publish_time_ns": h.publish_time_ns,
    })
}

fn scan_json(s: &LaserScan) -> Value {
    json!({
        "header": header_json(&s.header),
        "angle_min_rad": s.angle_min_rad,
        "angle_increment_rad": s.angle_increment_rad,
        "range_min_m": s.range_min_m,
        "range_max_m": s.range_max_m,
        "scan_period_s": s.scan_period_s,
        "sensor": [s.sensor_x_m, s.sensor_y_m, s.sensor_yaw_rad],
        "beam_count": s.beam_count,
        "truncated_beams": s.truncated_beams,
        "ranges_m": s.ranges().iter().map(|&r| number(f64::from(r))).collect::<Vec<_>>(),
    })
}

fn odometry_json(o: &Odometry) -> Value {
    json!({
        "header": header_json(&o.header),
        "stamp_ns": o.stamp_ns,
        "x_m": o.x_m, "y_m": o.y_m, "yaw_rad": o.yaw_rad,
        "v_m_s": o.v_m_s, "omega_rad_s": o.omega_rad_s,
    })
}

fn obstacles_json(o: &TrackedObstacles) -> Value {
    json!({
        "header": header_json(&o.header),
        "status": format!("{:?}", PerceptionStatus::from_code(o.status)),
        "robot": [o.robot_x_m, o.robot_y_m, o.robot_yaw_rad],
        "dt_s": o.dt_s,
        "invalid_beams": o.invalid_beams,
        "near_beams": o.near_beams,
        "truncated_tracks": o.truncated_tracks,
        "major": {
            "present": o.major.present != 0,
            "track_id": o.major.track_id,
            "distance_mm": o.major.distance_mm,
            "closing_mm_s": o.major.closing_mm_s,
        },
        "tracks": o.tracks().iter().map(|t| json!({
            "id": t.id,
            "moving": t.is_moving(),
            "classified": t.is_classified(),
            "x_m": t.x_m, "y_m": t.y_m,
            "vx_m_s": t.vx_m_s, "vy_m_s": t.vy_m_s,
            "radius_m": t.radius_m,
            "age_scans": t.age_scans,
        })).collect::<Vec<_>>(),
    })
}

fn command_json(c: &VelocityCommand) -> Value {
    let inputs = (c.fuzzy_input_count as usize).min(c.input_memberships.len());
    let outputs = (c.fuzzy_output_count as usize).min(c.output_strengths.len());
    json!({
        "header": header_json(&c.header),
        "status": format!("{:?}", CommandStatus::from_code(c.status)),
        "target": format!("{:?}", TargetKind::from_code(c.target_kind)),
        "target_m": [c.target_x_m, c.target_y_m],
        "waypoint_index": c.waypoint_index,
        "v_wmr_m_s": c.v_wmr_m_s,
        "phi_err_rad": c.phi_err_rad,
        "left_m_s": c.left_m_s,
        "right_m_s": c.right_m_s,
        "fuzzy_output": c.fuzzy_output,
        "v_fuzzy_m_s": c.v_fuzzy_m_s,
        "v_cap_m_s": number(c.v_cap_m_s),
        "distance_mm": c.distance_mm,
        "closing_mm_s": c.closing_mm_s,
        "input_memberships": c.input_memberships[..inputs].iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
        "output_strengths": c.output_strengths[..outputs].to_vec(),
    })
}

fn actuator_json(a: &ActuatorState) -> Value {
    json!({
        "header": header_json(&a.header),
        "stop_reason": format!("{:?}", StopReason::from_code(a.stop_reason)),
        "command_seq": a.command_seq,
        "command_age_ms": a.command_age_ns as f64 * 1e-6,
        "watchdog_stops": a.watchdog_stops,
        "commanded_m_s": [a.commanded_left_m_s, a.commanded_right_m_s],
        "applied_m_s": [a.applied_left_m_s, a.applied_right_m_s],
        "measured_m_s": [a.measured_left_m_s, a.measured_right_m_s],
    })
}

fn timing_json(t: &StageTiming) -> Value {
    json!({
        "header": header_json(&t.header),
        "service": ipc_types::ServiceId::from_code(t.service).map(|s| s.name()),
        "pid": t.pid,
        "cycle": t.cycle,
        "wake_lateness_ns": t.wake_lateness_ns,
        "cycle_run_ns": t.cycle_run_ns,
        "input_latency_ns": t.input_latency_ns,
        "origin_latency_ns": t.origin_latency_ns,
        "overruns": t.overruns,
        "deadline_misses": t.deadline_misses,
        "watchdog_stops": t.watchdog_stops,
        "truncations": t.truncations,
        "input_gaps": t.input_gaps,
        "log_drops": t.log_drops,
    })
}

fn request_json(r: &PlannerRequest) -> Value {
    json!({
        "header": header_json(&r.header),
        "received_ns": r.received_ns,
        "v_m_s": number(r.v_m_s),
        "omega_rad_s": number(r.omega_rad_s),
    })
}

fn route_json(r: &RouteUpdate) -> Value {
    let waypoints: Vec<Value> = r
        .waypoints()
        .iter()
        .map(|&[x, y]| json!([number(x), number(y)]))
        .collect();
    json!({
        "header": header_json(&r.header),
        "waypoints": waypoints,
        "thinned": r.thinned,
    })
}

fn status_json(s: &SimStatus) -> Value {
    json!({
        "header": header_json(&s.header),
        "sim_time_s": s.sim_time_s,
        "pose": [s.x_m, s.y_m, s.yaw_rad],
        "speed_m_s": s.speed_m_s,
        "goal_reached": s.goal_reached != 0,
        "done": s.done != 0,
        "collisions": s.collisions,
        "robot_fault_collisions": s.robot_fault_collisions,
        "min_clearance_m": number(s.min_clearance_m),
        "scans": s.scans,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Zeroable;

    #[test]
    fn a_planner_request_prints_its_speeds_and_arrival() {
        let mut request = PlannerRequest::zeroed();
        request.received_ns = 42;
        request.v_m_s = 0.5;
        request.omega_rad_s = f64::NAN;
        let line = request_json(&request);
        assert_eq!(line["received_ns"], 42);
        assert_eq!(line["v_m_s"], 0.5);
        assert_eq!(line["omega_rad_s"], "NaN");
    }

    #[test]
    fn a_route_prints_only_the_waypoints_it_holds() {
        let mut route = RouteUpdate::zeroed();
        route.waypoint_count = 2;
        route.thinned = 3;
        route.waypoints_m[0] = [1.0, 2.0];
        route.waypoints_m[1] = [3.0, -4.0];
        route.waypoints_m[2] = [9.0, 9.0];
        let line = route_json(&route);
        assert_eq!(line["waypoints"], json!([[1.0, 2.0], [3.0, -4.0]]));
        assert_eq!(line["thinned"], 3);
    }
}
