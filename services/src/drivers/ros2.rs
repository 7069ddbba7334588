//! The `ros2` driver: scans and odometry from ROS 2 over DDS
//! (`sensor_msgs/LaserScan` on `lidar.ros2.topic`, `nav_msgs/Odometry` on
//! `lidar.ros2.odom_topic`, both with the sensor-data QoS), republished on
//! the set's `scan` and `odom` topics. Paced by the messages: the loop
//! watches one descriptor that is readable when either reader has data.
//!
//! The header stamps are mapped to our monotonic clock ([`StampClock`]):
//! the scan's origin time is when it was taken, as near as the publisher's
//! clock tells, so the actuator's command timeout counts from there. A
//! message that cannot be used (see [`check_scan`], a wrong frame, an
//! odometry that is not finite, bytes that do not decode) is counted,
//! logged and dropped; beams beyond the `scan` topic's capacity are
//! truncated and counted.
//!
//! In filter mode it also reads the outside planner's velocity
//! (`geometry_msgs/Twist` on `lidar.ros2.cmd_vel_in_topic`, the commands'
//! QoS) and forwards each as a [`PlannerRequest`] on `cmd_in`, stamped with
//! its arrival: this node is the set's one ROS 2 reader, so the fuzzy
//! controller stays free of DDS. A request that is not finite is counted
//! and dropped.
//!
//! A lost peer is no scans: the tracker's input deadline then reports
//! stale perception and the wheels stop, as with any dead lidar.

use ipc_types::{LaserScan, Odometry, PlannerRequest, topic};
use lidar_drivers::grid::BeamMasks;
use ros2_client::Subscription;
use ros2_link::msgs::geometry::Twist;
use ros2_link::msgs::nav::Odometry as RosOdometry;
use ros2_link::msgs::sensor::LaserScan as RosScan;
use ros2_link::node::{RosNode, domain_id_from_env};
use ros2_link::qos;
use ros2_link::readiness::Readiness;
use ros2_link::scan_check::check_scan;
use ros2_link::stamp::StampClock;

use super::{LidarDriver, ScanMeta, TickOutcome, mount_f32};
use crate::config::LidarConfig;
use crate::stage::StageError;
use runtime::clock::monotonic_ns;
use runtime::ipc::{Bus, TopicPublisher};

/// The loop's tick, ns: a backstop that takes what a missed wake-up left.
const TICK_NS: u64 = 50_000_000;
/// Most samples taken from one reader in one wake-up.
const MAX_TAKES: usize = 32;
const SCANS: usize = 1;
const ODOMETRY: usize = 2;
const REQUESTS: usize = 3;

/// What the driver refused, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RefusedCounts {
    /// Scans refused by [`check_scan`].
    pub malformed_scans: u64,
    /// Scans or odometry in another frame than configured.
    pub wrong_frame: u64,
    /// Odometry with a non-finite pose or velocity, or a zero quaternion.
    pub bad_odometry: u64,
    /// Samples whose bytes did not decode as their type.
    pub undecodable: u64,
    /// Header stamps before the epoch or with a nanosecond field >= 1e9.
    pub bad_stamps: u64,
    /// Planner velocities (filter mode) that are not finite.
    pub bad_requests: u64,
}

impl RefusedCounts {
    fn total(&self) -> u64 {
        self.malformed_scans
            + self.wrong_frame
            + self.bad_odometry
            + self.undecodable
            + self.bad_stamps
            + self.bad_requests
    }
}

/// Scans and odometry from a ROS 2 node.
pub struct Ros2Driver {
    readiness: Readiness,
    scans_in: Subscription<RosScan>,
    odometry_in: Subscription<RosOdometry>,
    odometry: TopicPublisher<Odometry>,
    /// Filter mode: the planner's velocity in, and out on `cmd_in`.
    requests: Option<(Subscription<Twist>, TopicPublisher<PlannerRequest>)>,
    laser_frame: String,
    odom_frame: String,
    base_frame: String,
    mount: [f64; 3],
    masks: BeamMasks,
    scan_clock: StampClock,
    odometry_clock: StampClock,
    seq: u64,
    refused: RefusedCounts,
    // Last, so the readers above are dropped before their participant.
    _node: RosNode,
}

impl Ros2Driver {
    /// Joins the domain of `ROS_DOMAIN_ID` as the node `dodger_lidar` and
    /// subscribes to the configured topics; with `forward_requests` (filter
    /// mode) to the planner's velocity too.
    pub fn new(
        config: &LidarConfig,
        bus: &Bus,
        forward_requests: bool,
    ) -> Result<Self, StageError> {
        let ros = &config.ros2;
        let mut node = RosNode::new("dodger_lidar", domain_id_from_env()?)?;
        let mut scans_in = node.subscription::<RosScan>(&ros.topic, &qos::sensor_data())?;
        let mut odometry_in =
            node.subscription::<RosOdometry>(&ros.odom_topic, &qos::sensor_data())?;
        let readiness = Readiness::new(4).map_err(ros2_link::node::LinkError::from)?;
        readiness
            .register(&mut scans_in, SCANS)
            .map_err(ros2_link::node::LinkError::from)?;
        readiness
            .register(&mut odometry_in, ODOMETRY)
            .map_err(ros2_link::node::LinkError::from)?;
        let requests = if forward_requests {
            let mut reader = node.subscription::<Twist>(&ros.cmd_vel_in_topic, &qos::commands())?;
            readiness
                .register(&mut reader, REQUESTS)
                .map_err(ros2_link::node::LinkError::from)?;
            Some((reader, bus.publisher(topic::CMD_IN)?))
        } else {
            None
        };
        tracing::info!(
            domain = node.domain_id(),
            scans = %ros.topic,
            odometry = %ros.odom_topic,
            requests = forward_requests.then_some(ros.cmd_vel_in_topic.as_str()),
            "ROS 2 node up"
        );
        let jump_ns = (ros.clock_jump_ms * 1e6) as u64;
        Ok(Self {
            readiness,
            scans_in,
            odometry_in,
            odometry: bus.publisher(topic::ODOM)?,
            requests,
            laser_frame: ros.laser_frame.clone(),
            odom_frame: ros.odom_frame.clone(),
            base_frame: ros.base_frame.clone(),
            mount: config.mount,
            masks: BeamMasks::new(&config.masks),
            scan_clock: StampClock::new(jump_ns),
            odometry_clock: StampClock::new(jump_ns),
            seq: 0,
            refused: RefusedCounts::default(),
            _node: node,
        })
    }

    /// What was refused so far.
    pub fn refused(&self) -> RefusedCounts {
        self.refused
    }

    /// Takes every sample both readers hold and publishes what is usable.
    fn take_all(
        &mut self,
        scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError> {
        let before = self.refused;
        let jumps_before = self.scan_clock.jumps() + self.odometry_clock.jumps();
        for _ in 0..MAX_TAKES {
            match self.odometry_in.take() {
                Ok(Some((message, _))) => self.odometry_message(&message)?,
                Ok(None) => break,
                Err(_) => self.refused.undecodable += 1,
            }
        }
        self.forward_requests()?;
        let mut outcome = TickOutcome::default();
        for _ in 0..MAX_TAKES {
            match self.scans_in.take() {
                Ok(Some((message, _))) => self.scan_message(&message, scans, &mut outcome)?,
                Ok(None) => break,
                Err(_) => self.refused.undecodable += 1,
            }
        }
        if self.refused.total() > before.total() {
            tracing::warn!(refused = ?self.refused, "refused ROS 2 messages");
        }
        let jumps = self.scan_clock.jumps() + self.odometry_clock.jumps();
        if jumps > jumps_before {
            tracing::warn!(
                jumps,
                scan_offset_ns = self.scan_clock.offset_ns(),
                "a ROS 2 publisher's clock jumped: its offset is taken anew"
            );
        }
        Ok(outcome)
    }

    fn scan_message(
        &mut self,
        message: &RosScan,
        scans: &mut TopicPublisher<LaserScan>,
        outcome: &mut TickOutcome,
    ) -> Result<(), StageError> {
        if message.header.frame_id != self.laser_frame {
            self.refused.wrong_frame += 1;
            return Ok(());
        }
        if check_scan(message).is_err() {
            self.refused.malformed_scans += 1;
            return Ok(());
        }
        let Some(stamp_ns) = message.header.stamp.to_ns() else {
            self.refused.bad_stamps += 1;
            return Ok(());
        };
        let origin_ns = self.scan_clock.map(stamp_ns, monotonic_ns());
        let meta = ScanMeta {
            seq: self.seq,
            origin_ns,
            angle_min_rad: message.angle_min,
            angle_increment_rad: message.angle_increment,
            range_min_m: message.range_min,
            range_max_m: message.range_max,
            scan_period_s: message.scan_time.max(0.0),
            mount: mount_f32(self.mount),
        };
        let masks = &self.masks;
        let mut truncated = 0;
        scans.publish(|scan| {
            meta.write_to(scan);
            scan.set_ranges(&message.ranges);
            let kept = scan.beam_count as usize;
            let (angle_min, increment) = (
                f64::from(message.angle_min),
                f64::from(message.angle_increment),
            );
            for (i, range) in scan.ranges_m[..kept].iter_mut().enumerate() {
                if masks.excludes(angle_min + i as f64 * increment) {
                    *range = f32::NAN;
                }
            }
            truncated = u64::from(scan.truncated_beams);
        })?;
        self.seq += 1;
        outcome.scan = Some((meta.seq, origin_ns));
        outcome.truncated_beams += truncated;
        Ok(())
    }

    /// Forwards the planner's velocities received since the last call.
    fn forward_requests(&mut self) -> Result<(), StageError> {
        let Some((reader, out)) = &mut self.requests else {
            return Ok(());
        };
        for _ in 0..MAX_TAKES {
            match reader.take() {
                Ok(Some((twist, _))) => {
                    let (v, omega) = (twist.linear.x, twist.angular.z);
                    if !v.is_finite() || !omega.is_finite() {
                        self.refused.bad_requests += 1;
                        continue;
                    }
                    let received_ns = monotonic_ns();
                    out.publish(|r| {
                        r.received_ns = received_ns;
                        r.v_m_s = v;
                        r.omega_rad_s = omega;
                    })?;
                }
                Ok(None) => break,
                Err(_) => self.refused.undecodable += 1,
            }
        }
        Ok(())
    }

    fn odometry_message(&mut self, message: &RosOdometry) -> Result<(), StageError> {
        if message.header.frame_id != self.odom_frame || message.child_frame_id != self.base_frame {
            self.refused.wrong_frame += 1;
            return Ok(());
        }
        let pose = &message.pose.pose;
        let twist = &message.twist.twist;
        let yaw = pose.orientation.yaw();
        let values = [
            pose.position.x,
            pose.position.y,
            twist.linear.x,
            twist.angular.z,
        ];
        let (Some(yaw_rad), true) = (yaw, values.iter().all(|v| v.is_finite())) else {
            self.refused.bad_odometry += 1;
            return Ok(());
        };
        let Some(stamp_ns) = message.header.stamp.to_ns() else {
            self.refused.bad_stamps += 1;
            return Ok(());
        };
        let stamp_ns = self.odometry_clock.map(stamp_ns, monotonic_ns());
        self.odometry.publish(|o| {
            o.stamp_ns = stamp_ns;
            o.x_m = pose.position.x;
            o.y_m = pose.position.y;
            o.yaw_rad = yaw_rad;
            o.v_m_s = twist.linear.x;
            o.omega_rad_s = twist.angular.z;
        })?;
        Ok(())
    }
}

impl LidarDriver for Ros2Driver {
    fn tick_period_ns(&self) -> u64 {
        TICK_NS
    }

    fn tick(
        &mut self,
        _now_ns: u64,
        scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError> {
        self.take_all(scans)
    }

    fn device(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        Some(self.readiness.fd())
    }

    fn on_readable(
        &mut self,
        _now_ns: u64,
        scans: &mut TopicPublisher<LaserScan>,
    ) -> Result<TickOutcome, StageError> {
        self.readiness
            .clear()
            .map_err(ros2_link::node::LinkError::from)?;
        self.take_all(scans)
    }
}

impl Drop for Ros2Driver {
    fn drop(&mut self) {
        tracing::info!(refused = ?self.refused, scans = self.seq, "ROS 2 driver stopping");
    }
}
