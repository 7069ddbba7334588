//! Message layouts shared by the dodger processes.
//!
//! Every message is a plain `#[repr(C)]` struct of fixed size with no pointers
//! and no heap, so iceoryx2 can hand it from one process to another without
//! copying. Every message starts with the same [`Header`]; each stage copies
//! the origin fields forward, so any process can compute per-hop latency
//! (receive time minus [`Header::publish_time_ns`]) and sensor-to-actuator
//! latency (actuation time minus [`Header::origin_scan_time_ns`]).
//!
//! Times are `CLOCK_MONOTONIC` nanoseconds. Lengths are metres, angles radians
//! (counter-clockwise positive, x forward, y left, as in ROS REP-103), speeds
//! metres per second, except the fuzzy controller's inputs, which keep the
//! paper's millimetres.
//!
//! Fixed capacities ([`MAX_BEAMS`], [`MAX_TRACKS`], [`MAX_FUZZY_INPUTS`],
//! [`MAX_FUZZY_TERMS`]) are constants here; data over capacity is truncated
//! and counted in the message, never a crash.
//!
//! Status fields are plain `u32` codes rather than Rust enums, because a
//! message written by another process must never be able to hold an invalid
//! enum discriminant; the `from_code` functions turn them into enums.
//!
//! ```
//! use ipc_types::{LaserScan, Zeroable, MAX_BEAMS};
//!
//! let mut scan = LaserScan::zeroed();
//! scan.set_ranges(&[1.0, 2.0, f32::INFINITY]);
//! assert_eq!(scan.ranges(), &[1.0, 2.0, f32::INFINITY]);
//! assert_eq!(scan.truncated_beams, 0);
//! assert!(core::mem::size_of::<LaserScan>() > MAX_BEAMS * 4);
//! ```

pub use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

pub mod topic;

/// Most beams a [`LaserScan`] holds; a scan with more is truncated and counted.
pub const MAX_BEAMS: usize = 2048;
/// Most tracks a [`TrackedObstacles`] list holds; more are dropped and counted.
pub const MAX_TRACKS: usize = 64;
/// Most fuzzy-controller inputs whose memberships a [`VelocityCommand`] carries.
pub const MAX_FUZZY_INPUTS: usize = 4;
/// Most terms per fuzzy input, and most output terms, a [`VelocityCommand`] carries.
pub const MAX_FUZZY_TERMS: usize = 8;
/// Most waypoints a [`RouteUpdate`] holds; a longer route is thinned to fit.
pub const MAX_ROUTE_WAYPOINTS: usize = 64;

/// The fields every message starts with.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::Header")]
pub struct Header {
    /// Sequence number of this message on its topic, from 0, one per message.
    pub seq: u64,
    /// Sequence number of the scan this message was derived from.
    pub origin_scan_seq: u64,
    /// Time the originating scan was taken, monotonic ns.
    pub origin_scan_time_ns: u64,
    /// Time this message was published, monotonic ns.
    pub publish_time_ns: u64,
}

/// Implemented by every message: access to the common header and a zeroed value.
///
/// Every message is plain old data (`Pod`): any bytes are a valid value and
/// there is no padding, which lets a publisher initialise a loaned sample in
/// place and a recorder write a message as its bytes.
pub trait Message: ZeroCopySend + Pod + core::fmt::Debug {
    /// The message's header.
    fn header(&self) -> &Header;
    /// The message's header, for writing.
    fn header_mut(&mut self) -> &mut Header;
}

/// Declares a message code's `#[repr(u32)]` enum and its `from_code`,
/// which reads a code no variant has as the fallback named (a message may
/// come from another build, or be garbage).
macro_rules! code_enum {
    (
        $(#[$doc:meta])*
        pub enum $name:ident, unknown codes $fallback:ident {
            $($(#[$variant_doc:meta])* $variant:ident = $code:literal,)+
        }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$variant_doc])* $variant = $code,)+
        }

        impl $name {
            #[doc = concat!(
                "The value a code stands for; unknown codes are [`",
                stringify!($name), "::", stringify!($fallback), "`]."
            )]
            pub fn from_code(code: u32) -> Self {
                match code {
                    $($code => Self::$variant,)+
                    _ => Self::$fallback,
                }
            }
        }
    };
}

macro_rules! impl_message {
    ($($ty:ty),* $(,)?) => {
        $(impl Message for $ty {
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        })*
    };
}

/// One 2D lidar sweep, as ROS `sensor_msgs/LaserScan` has it, in the sensor's frame.
///
/// Beam `i` points at `angle_min_rad + i * angle_increment_rad`. A reading is a
/// valid return only when it is finite and inside `[range_min_m, range_max_m]`;
/// `+inf` means no return, `NaN` a dropout.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::LaserScan")]
pub struct LaserScan {
    /// Common header; for a scan the origin is the scan itself.
    pub header: Header,
    /// Angle of beam 0 in the sensor frame, rad.
    pub angle_min_rad: f32,
    /// Angle between consecutive beams, rad (positive: counter-clockwise).
    pub angle_increment_rad: f32,
    /// Smallest valid range, m.
    pub range_min_m: f32,
    /// Largest valid range, m.
    pub range_max_m: f32,
    /// Time between two scans of this sensor, s.
    pub scan_period_s: f32,
    /// Sensor mounting in the robot's base frame: x, m.
    pub sensor_x_m: f32,
    /// Sensor mounting in the robot's base frame: y, m.
    pub sensor_y_m: f32,
    /// Sensor mounting in the robot's base frame: yaw, rad.
    pub sensor_yaw_rad: f32,
    /// Number of beams held in `ranges_m`, at most [`MAX_BEAMS`].
    pub beam_count: u32,
    /// Beams the source had beyond [`MAX_BEAMS`], dropped.
    pub truncated_beams: u32,
    /// Ranges, m; only the first `beam_count` are meaningful.
    pub ranges_m: [f32; MAX_BEAMS],
}

impl LaserScan {
    /// The ranges of the beams this scan holds, m.
    pub fn ranges(&self) -> &[f32] {
        &self.ranges_m[..(self.beam_count as usize).min(MAX_BEAMS)]
    }

    /// Copies `ranges` in, truncating (and counting) what exceeds [`MAX_BEAMS`].
    pub fn set_ranges(&mut self, ranges: &[f32]) {
        let kept = ranges.len().min(MAX_BEAMS);
        self.ranges_m[..kept].copy_from_slice(&ranges[..kept]);
        self.beam_count = kept as u32;
        self.truncated_beams = (ranges.len() - kept) as u32;
    }
}

/// Where the robot is and how it moves, in the odometry frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::Odometry")]
pub struct Odometry {
    /// Common header; the origin fields carry the newest scan the publisher knew of.
    pub header: Header,
    /// Time the pose refers to, monotonic ns.
    pub stamp_ns: u64,
    /// Position x, m.
    pub x_m: f64,
    /// Position y, m.
    pub y_m: f64,
    /// Heading, rad, in (-pi, pi].
    pub yaw_rad: f64,
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Turn rate, rad/s (counter-clockwise positive).
    pub omega_rad_s: f64,
}

/// Flag bit of [`Track::flags`]: the track is classified as moving.
pub const TRACK_MOVING: u32 = 1;
/// Flag bit of [`Track::flags`]: the track was matched to a cluster in this scan.
pub const TRACK_SEEN: u32 = 1 << 1;
/// Flag bit of [`Track::flags`]: the track is the major obstacle.
pub const TRACK_MAJOR: u32 = 1 << 2;
/// Flag bit of [`Track::flags`]: the track has been seen whole for a full
/// motion window, so whether it moves is known; until then it may be either.
pub const TRACK_CLASSIFIED: u32 = 1 << 3;

/// One tracked obstacle, in the odometry frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::Track")]
pub struct Track {
    /// Track id, never reused within a run.
    pub id: u32,
    /// [`TRACK_MOVING`], [`TRACK_SEEN`], [`TRACK_MAJOR`], [`TRACK_CLASSIFIED`].
    pub flags: u32,
    /// Scans since the track started.
    pub age_scans: u32,
    /// Scans in a row the track went unmatched.
    pub missed_scans: u32,
    /// Estimated centre x, m.
    pub x_m: f64,
    /// Estimated centre y, m.
    pub y_m: f64,
    /// Estimated velocity x, m/s.
    pub vx_m_s: f64,
    /// Estimated velocity y, m/s.
    pub vy_m_s: f64,
    /// Radius of the cluster, m.
    pub radius_m: f64,
    /// Predicted centre at the next scan x, m (paper Eq. 4).
    pub predicted_x_m: f64,
    /// Predicted centre at the next scan y, m.
    pub predicted_y_m: f64,
    /// What the track is: a [`MotionState`] as its `u32` (0 static, 1
    /// stopped, 2 moving). [`TRACK_MOVING`] is set exactly when it is moving.
    pub state: u32,
    /// Padding to keep the layout explicit; always 0.
    pub reserved: u32,
}

/// What a track is, as [`Track::state`] carries it (issue 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MotionState {
    /// It has never moved: structure, parked things, a person who has
    /// stood still since first seen.
    #[default]
    Static = 0,
    /// It has moved and stands now: a walker who stopped.
    Stopped = 1,
    /// It moves now.
    Moving = 2,
}

impl MotionState {
    /// The state a [`Track::state`] value names; an unknown value is static.
    pub fn from_u32(value: u32) -> Self {
        match value {
            1 => Self::Stopped,
            2 => Self::Moving,
            _ => Self::Static,
        }
    }

    /// The lower-case name (`static`, `stopped`, `moving`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Static => "static",
            Self::Stopped => "stopped",
            Self::Moving => "moving",
        }
    }
}

impl Track {
    /// What the track is: static, stopped or moving.
    pub fn track_state(&self) -> MotionState {
        MotionState::from_u32(self.state)
    }

    /// Whether the track is a walker: it moves, or it moved and stopped.
    pub fn is_walker(&self) -> bool {
        self.track_state() != MotionState::Static
    }

    /// Whether the track is classified as moving.
    pub fn is_moving(&self) -> bool {
        self.flags & TRACK_MOVING != 0
    }

    /// Whether the track has been watched long enough to know if it moves.
    pub fn is_classified(&self) -> bool {
        self.flags & TRACK_CLASSIFIED != 0
    }
}

/// The major obstacle (paper Eq. 5) and the controller inputs it produced.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::MajorObstacle")]
pub struct MajorObstacle {
    /// 1 when a major obstacle was selected, 0 when none (then the inputs are
    /// the "nothing near" values: 1000 mm and 0 mm/s).
    pub present: u32,
    /// Id of the selected track.
    pub track_id: u32,
    /// Controller input 1: distance now, mm (clamped at 0).
    pub distance_mm: f64,
    /// Controller input 2: closing speed, mm/s, positive when approaching.
    pub closing_mm_s: f64,
    /// Distance now before clamping at 0, m (negative inside the safety margin).
    pub raw_distance_m: f64,
    /// Predicted distance at the next scan before clamping, m.
    pub predicted_distance_m: f64,
}

code_enum! {
    /// Perception status of a [`TrackedObstacles`] list.
    pub enum PerceptionStatus, unknown codes Fault {
        /// Built from a fresh scan.
        Ok = 0,
        /// No scan arrived within the deadline; the list is empty and must not be trusted.
        Stale = 1,
        /// The scan could not be used (bad geometry, no pose); the list is empty.
        Fault = 2,
    }
}

/// The free space the steering sees: one range per beam, in the sensor frame,
/// with moving obstacles drawn at their predicted positions.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::FreeSpace")]
pub struct FreeSpace {
    /// Angle of beam 0 in the sensor frame, rad.
    pub angle_min_rad: f32,
    /// Angle between consecutive beams, rad.
    pub angle_increment_rad: f32,
    /// Range up to which the beam direction is free, m; invalid beams hold `range_max_m`.
    pub range_max_m: f32,
    /// Number of beams held in `free_range_m`.
    pub beam_count: u32,
    /// Sensor mounting in the base frame: x, m.
    pub sensor_x_m: f32,
    /// Sensor mounting in the base frame: y, m.
    pub sensor_y_m: f32,
    /// Sensor mounting in the base frame: yaw, rad.
    pub sensor_yaw_rad: f32,
    /// Padding to keep the layout explicit; always 0.
    pub reserved: u32,
    /// Free range per beam, m.
    pub free_range_m: [f32; MAX_BEAMS],
}

impl FreeSpace {
    /// The free ranges of the beams held, m.
    pub fn ranges(&self) -> &[f32] {
        &self.free_range_m[..(self.beam_count as usize).min(MAX_BEAMS)]
    }
}

/// The tracker's output for one scan: tracks, the major obstacle with the
/// controller inputs, and the free space for steering.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::TrackedObstacles")]
pub struct TrackedObstacles {
    /// Common header; origin is the scan this list was built from.
    pub header: Header,
    /// A [`PerceptionStatus`] code.
    pub status: u32,
    /// Number of tracks held in `tracks`.
    pub track_count: u32,
    /// Tracks that did not fit into [`MAX_TRACKS`] in this scan.
    pub truncated_tracks: u32,
    /// Beams of the scan that were not valid returns.
    pub invalid_beams: u32,
    /// Of those, beams with a finite reading below the range minimum:
    /// something too close to measure (or a driver's zero for "no reading").
    pub near_beams: u32,
    /// The period of the scans the list was built from, s (0 when the scans
    /// did not say): the period the next stage's input deadline counts in.
    pub scan_period_s: f32,
    /// Robot pose at scan time in the odometry frame: x, m.
    pub robot_x_m: f64,
    /// Robot pose at scan time: y, m.
    pub robot_y_m: f64,
    /// Robot pose at scan time: heading, rad.
    pub robot_yaw_rad: f64,
    /// Time since the previous scan used for velocities and prediction, s.
    pub dt_s: f64,
    /// The major obstacle and the controller inputs.
    pub major: MajorObstacle,
    /// The tracks; only the first `track_count` are meaningful.
    pub tracks: [Track; MAX_TRACKS],
    /// Free space for the steering.
    pub free_space: FreeSpace,
}

impl TrackedObstacles {
    /// The tracks this list holds.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks[..(self.track_count as usize).min(MAX_TRACKS)]
    }

    /// The list's [`PerceptionStatus`].
    pub fn perception_status(&self) -> PerceptionStatus {
        PerceptionStatus::from_code(self.status)
    }
}

code_enum! {
    /// Why a [`VelocityCommand`] drives or holds the robot.
    pub enum CommandStatus, unknown codes Fault {
        /// Driving along the path (the speed may still be 0: the fuzzy stop).
        Drive = 0,
        /// The last waypoint is reached; holding.
        GoalReached = 1,
        /// Perception is stale or faulty; holding.
        StalePerception = 2,
        /// Odometry is missing or stale; holding.
        StaleOdometry = 3,
        /// No free direction towards the path; holding and waiting.
        Blocked = 4,
        /// An input was unusable (NaN, out of range); holding.
        Fault = 5,
        /// Too many beams read closer than the sensor can measure: something
        /// covers it; holding.
        SensorBlocked = 6,
        /// Filter mode: no fresh velocity request from the outside planner
        /// (older than `controller.filter.input_timeout_ms`, or none yet); holding.
        StaleRequest = 7,
    }
}

code_enum! {
    /// How the local target of a [`VelocityCommand`] was chosen.
    pub enum TargetKind, unknown codes None {
        /// No target (holding).
        None = 0,
        /// The straight line to the waypoint is free: the waypoint itself.
        Waypoint = 1,
        /// The line is blocked: the cheapest point in a free gap.
        Gap = 2,
    }
}

/// The fuzzy velocity controller's command, with what produced it.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::VelocityCommand")]
pub struct VelocityCommand {
    /// Common header; origin is the scan the command was computed from.
    pub header: Header,
    /// A [`CommandStatus`] code.
    pub status: u32,
    /// A [`TargetKind`] code.
    pub target_kind: u32,
    /// Index of the waypoint being approached.
    pub waypoint_index: u32,
    /// Number of fuzzy inputs whose memberships are held (at most [`MAX_FUZZY_INPUTS`]).
    pub fuzzy_input_count: u32,
    /// Number of output terms whose strengths are held (at most [`MAX_FUZZY_TERMS`]).
    pub fuzzy_output_count: u32,
    /// 1 when the safety supervisor lowered the fuzzy speed, else 0.
    pub capped: u32,
    /// Linear speed command of the robot centre, m/s (paper `v_wmr`).
    pub v_wmr_m_s: f64,
    /// Heading error, rad, wrapped to (-pi, pi] (paper Eq. 1).
    pub phi_err_rad: f64,
    /// Left wheel speed, m/s.
    pub left_m_s: f64,
    /// Right wheel speed, m/s.
    pub right_m_s: f64,
    /// Defuzzified output in the paper's units (0 to 7), before `speed_scale`.
    pub fuzzy_output: f64,
    /// Speed the fuzzy controller asked for, m/s.
    pub v_fuzzy_m_s: f64,
    /// Speed cap of the safety supervisor, m/s (infinite when off).
    pub v_cap_m_s: f64,
    /// Controller input: distance, mm.
    pub distance_mm: f64,
    /// Controller input: closing speed, mm/s.
    pub closing_mm_s: f64,
    /// Local target x in the odometry frame, m.
    pub target_x_m: f64,
    /// Local target y in the odometry frame, m.
    pub target_y_m: f64,
    /// Membership of each input in each of its terms, in configuration order.
    pub input_memberships: [[f32; MAX_FUZZY_TERMS]; MAX_FUZZY_INPUTS],
    /// Strength of each output term after aggregation, in configuration order.
    pub output_strengths: [f32; MAX_FUZZY_TERMS],
}

impl VelocityCommand {
    /// The command's [`CommandStatus`].
    pub fn command_status(&self) -> CommandStatus {
        CommandStatus::from_code(self.status)
    }
}

code_enum! {
    /// Why the actuator holds the wheels at zero.
    pub enum StopReason, unknown codes BackendFault {
        /// Not stopped: applying a fresh command.
        None = 0,
        /// No command received since start.
        NoCommandYet = 1,
        /// The newest command is older than `command_timeout`.
        CommandTimeout = 2,
        /// The command itself asks for zero speed.
        CommandedStop = 3,
        /// Shutting down.
        Shutdown = 4,
        /// The wheel backend reported a fault.
        BackendFault = 5,
        /// A command arrived with non-finite or out-of-range wheel speeds.
        InvalidCommand = 6,
    }
}

/// What the actuator applies to the wheels, and why.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::ActuatorState")]
pub struct ActuatorState {
    /// Common header; origin is the scan of the command being applied.
    pub header: Header,
    /// A [`StopReason`] code.
    pub stop_reason: u32,
    /// Padding to keep the layout explicit; always 0.
    pub reserved: u32,
    /// Sequence number of the newest command received.
    pub command_seq: u64,
    /// Age of the newest command at this cycle, ns.
    pub command_age_ns: u64,
    /// Times the watchdog stopped the wheels since start.
    pub watchdog_stops: u64,
    /// Left wheel speed the command asked for, m/s.
    pub commanded_left_m_s: f64,
    /// Right wheel speed the command asked for, m/s.
    pub commanded_right_m_s: f64,
    /// Left wheel speed sent to the backend after acceleration limiting, m/s.
    pub applied_left_m_s: f64,
    /// Right wheel speed sent to the backend after acceleration limiting, m/s.
    pub applied_right_m_s: f64,
    /// Left wheel speed the backend reports, m/s.
    pub measured_left_m_s: f64,
    /// Right wheel speed the backend reports, m/s.
    pub measured_right_m_s: f64,
}

/// Wheel speeds, between the actuator and its backend (command or measurement).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::WheelSpeeds")]
pub struct WheelSpeeds {
    /// Common header.
    pub header: Header,
    /// Time the speeds refer to, monotonic ns.
    pub stamp_ns: u64,
    /// Left wheel, m/s.
    pub left_m_s: f64,
    /// Right wheel, m/s.
    pub right_m_s: f64,
}

/// A velocity an outside planner asks for (filter mode,
/// `controller.mode = "filter"`), as the `ros2` lidar driver received it on
/// its ROS topic: the fuzzy controller passes it on limited.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::PlannerRequest")]
pub struct PlannerRequest {
    /// Common header (no scan origin: the request comes from outside).
    pub header: Header,
    /// When the request arrived, monotonic ns: its age decides staleness.
    pub received_ns: u64,
    /// Forward speed asked for, m/s (REP-103: x forward).
    pub v_m_s: f64,
    /// Yaw rate asked for, rad/s (counter-clockwise positive).
    pub omega_rad_s: f64,
}

/// A route that replaces the one the fuzzy controller follows, from
/// outside the set at run time (the bridge: a `nav_msgs/Path` or a goal
/// pose), in the odometry frame; the last waypoint is the goal.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::RouteUpdate")]
pub struct RouteUpdate {
    /// Common header (no scan origin: the route comes from outside).
    pub header: Header,
    /// Waypoints held, 1 to [`MAX_ROUTE_WAYPOINTS`].
    pub waypoint_count: u32,
    /// Waypoints of the source left out to fit (thinned), 0 when none.
    pub thinned: u32,
    /// The waypoints, m: `[x, y]`.
    pub waypoints_m: [[f64; 2]; MAX_ROUTE_WAYPOINTS],
}

impl RouteUpdate {
    /// The waypoints held.
    pub fn waypoints(&self) -> &[[f64; 2]] {
        &self.waypoints_m[..(self.waypoint_count as usize).min(MAX_ROUTE_WAYPOINTS)]
    }
}

/// The simulated world's own account of the episode (sim driver only): the
/// truth the robot does not see, for the launcher's summary and tests.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::SimStatus")]
pub struct SimStatus {
    /// Common header.
    pub header: Header,
    /// Sim time since the episode started, s.
    pub sim_time_s: f64,
    /// True robot pose: x, m.
    pub x_m: f64,
    /// True robot pose: y, m.
    pub y_m: f64,
    /// True robot heading, rad.
    pub yaw_rad: f64,
    /// True forward speed, m/s.
    pub speed_m_s: f64,
    /// Time the goal was reached, s; negative while not reached.
    pub time_to_goal_s: f64,
    /// Smallest clearance to anything so far, m.
    pub min_clearance_m: f64,
    /// Smallest clearance to moving obstacles so far, m.
    pub min_moving_clearance_m: f64,
    /// Time stopped before the goal so far, s.
    pub stopped_time_s: f64,
    /// Path driven so far, m.
    pub path_length_m: f64,
    /// Scans taken so far.
    pub scans: u64,
    /// Collisions so far.
    pub collisions: u32,
    /// Collisions while the robot moved, so far.
    pub robot_fault_collisions: u32,
    /// 1 once the goal is reached.
    pub goal_reached: u32,
    /// 1 once the episode is over (goal or time limit).
    pub done: u32,
}

/// Which service a [`StageTiming`] message comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u32)]
pub enum ServiceId {
    /// The lidar acquisition process.
    Lidar = 1,
    /// The obstacle tracker.
    Tracker = 2,
    /// The fuzzy velocity controller.
    FuzzyController = 3,
    /// The wheel actuator.
    Actuator = 4,
    /// The monitor.
    Monitor = 5,
}

impl ServiceId {
    /// Every service, in pipeline order.
    pub const ALL: [ServiceId; 5] = [
        Self::Lidar,
        Self::Tracker,
        Self::FuzzyController,
        Self::Actuator,
        Self::Monitor,
    ];

    /// The service a code stands for, if any.
    pub fn from_code(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|s| *s as u32 == code)
    }

    /// The service's process name, as the launcher and the logs use it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lidar => "lidar",
            Self::Tracker => "tracker",
            Self::FuzzyController => "fuzzy-controller",
            Self::Actuator => "actuator",
            Self::Monitor => "monitor",
        }
    }
}

/// One cycle's timing and the running health counters of a service.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Zeroable, Pod)]
#[type_name("dodger::StageTiming")]
pub struct StageTiming {
    /// Common header; origin is the scan the cycle worked on (0 when none).
    pub header: Header,
    /// A [`ServiceId`] code.
    pub service: u32,
    /// Process id of the service.
    pub pid: u32,
    /// Cycle number since the service started.
    pub cycle: u64,
    /// How late the cycle woke against its deadline or its input's publish time, ns.
    pub wake_lateness_ns: u64,
    /// How long the cycle's work took, ns: from waking to its output's
    /// publish stamp if it published one (tracker, fuzzy controller), else
    /// to the end of the cycle.
    pub cycle_run_ns: u64,
    /// Receive time minus the input's publish time, ns (0 when the cycle had no new input).
    pub input_latency_ns: u64,
    /// Time from the origin scan to this cycle's output, ns (0 when none).
    pub origin_latency_ns: u64,
    /// Cycles that ran past their period, since start.
    pub overruns: u64,
    /// Inputs that did not arrive within their deadline, since start.
    pub deadline_misses: u64,
    /// Watchdog stops, since start.
    pub watchdog_stops: u64,
    /// Data truncated to fit a message capacity, since start (beams, tracks).
    pub truncations: u64,
    /// Input messages missed, from gaps in their sequence numbers, since start.
    pub input_gaps: u64,
    /// Log records dropped because the log queue was full, since start.
    pub log_drops: u64,
}

impl_message!(
    LaserScan,
    Odometry,
    TrackedObstacles,
    VelocityCommand,
    ActuatorState,
    WheelSpeeds,
    StageTiming,
    SimStatus,
    PlannerRequest,
    RouteUpdate,
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_reads_back_as_its_variant_and_an_unknown_one_as_the_fallback() {
        for status in [
            CommandStatus::Drive,
            CommandStatus::GoalReached,
            CommandStatus::StalePerception,
            CommandStatus::StaleOdometry,
            CommandStatus::Blocked,
            CommandStatus::Fault,
            CommandStatus::SensorBlocked,
            CommandStatus::StaleRequest,
        ] {
            assert_eq!(CommandStatus::from_code(status as u32), status);
        }
        assert_eq!(CommandStatus::from_code(99), CommandStatus::Fault);
        assert_eq!(PerceptionStatus::from_code(1), PerceptionStatus::Stale);
        assert_eq!(PerceptionStatus::from_code(3), PerceptionStatus::Fault);
        assert_eq!(TargetKind::from_code(2), TargetKind::Gap);
        assert_eq!(TargetKind::from_code(7), TargetKind::None);
        assert_eq!(StopReason::from_code(6), StopReason::InvalidCommand);
        assert_eq!(StopReason::from_code(u32::MAX), StopReason::BackendFault);
    }
}
