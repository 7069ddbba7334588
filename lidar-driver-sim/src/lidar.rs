//! The simulated 2D lidar: one instantaneous sweep of ray casts from the
//! sensor's mounting pose, with Gaussian range noise and random dropouts.
//!
//! Beam `i` points at `angle_min + i * angle_increment` in the sensor frame. A
//! full circle (`fov_deg` = 360) has `beams` evenly spaced beams starting at
//! -pi; a smaller field of view has its first and last beam on its edges, as
//! real drivers report `angle_min` and `angle_max`.
//!
//! Cost: the shapes are visited once each, not once per beam. A shape farther
//! than `range_max_m` is skipped; otherwise only the beams inside its angular
//! extent (plus one either side, against rounding) are cast against it, into
//! a range buffer allocated at construction.

use std::f64::consts::{PI, TAU};

use controller::geometry::Pose2;
use ipc_types::LaserScan;
use nalgebra::Vector2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::raycast::{Shape, ray_circle, ray_segment};
use crate::scenario::LidarSpec;

/// A simulated 2D lidar mounted on the robot.
#[derive(Debug, Clone)]
pub struct Lidar {
    spec: LidarSpec,
    mount: Pose2,
    angle_min_rad: f64,
    angle_increment_rad: f64,
    /// Beam directions in the sensor frame (cos, sin).
    beam_dirs: Vec<Vector2<f64>>,
    /// True range of each beam in the scan being built, m.
    true_ranges_m: Vec<f64>,
    rng: ChaCha8Rng,
    /// Beams left before the next dropout, across scans.
    beams_to_dropout: u64,
    /// Scans taken, the next scan's sequence number.
    scans: u64,
}

impl Lidar {
    /// The lidar a validated scenario entry describes; `rng` draws the noise
    /// and dropouts.
    pub(crate) fn new(spec: &LidarSpec, mut rng: ChaCha8Rng) -> Self {
        let fov_rad = spec.fov_deg.to_radians();
        let full_circle = spec.fov_deg >= 360.0;
        let (angle_min_rad, angle_increment_rad) = if full_circle {
            (-PI, TAU / spec.beams as f64)
        } else {
            (-0.5 * fov_rad, fov_rad / (spec.beams - 1) as f64)
        };
        let beam_dirs = (0..spec.beams)
            .map(|i| {
                let (sin, cos) = (angle_min_rad + i as f64 * angle_increment_rad).sin_cos();
                Vector2::new(cos, sin)
            })
            .collect();
        let [x_m, y_m, yaw_rad] = spec.mount;
        Self {
            spec: spec.clone(),
            mount: Pose2::new(x_m, y_m, yaw_rad),
            angle_min_rad,
            angle_increment_rad,
            beam_dirs,
            true_ranges_m: vec![f64::INFINITY; spec.beams],
            beams_to_dropout: beams_to_dropout(&mut rng, spec.dropout_probability),
            rng,
            scans: 0,
        }
    }

    /// The lidar's configuration.
    pub fn spec(&self) -> &LidarSpec {
        &self.spec
    }

    /// Angle of beam 0 in the sensor frame, rad.
    pub fn angle_min_rad(&self) -> f64 {
        self.angle_min_rad
    }

    /// Angle between consecutive beams, rad.
    pub fn angle_increment_rad(&self) -> f64 {
        self.angle_increment_rad
    }

    /// Takes one scan of `shapes` (world frame) from a robot at `robot_pose`
    /// into `out`, stamped `stamp_ns`; see [`crate::World::scan`].
    pub(crate) fn scan(
        &mut self,
        robot_pose: &Pose2,
        shapes: &[Shape],
        stamp_ns: u64,
        out: &mut LaserScan,
    ) {
        let sensor = robot_pose.compose(&self.mount);
        self.cast_all(&sensor, shapes);

        let beams = self.beam_dirs.len();
        for (reading, &true_range) in out.ranges_m[..beams].iter_mut().zip(&self.true_ranges_m) {
            let dropout = self.beams_to_dropout == 0;
            self.beams_to_dropout = if dropout {
                beams_to_dropout(&mut self.rng, self.spec.dropout_probability)
            } else {
                self.beams_to_dropout - 1
            };
            *reading = if dropout {
                f32::NAN
            } else if true_range > self.spec.range_max_m {
                f32::INFINITY
            } else if self.spec.noise_std_m > 0.0 {
                let noise: f64 = self.rng.sample(StandardNormal);
                (true_range + self.spec.noise_std_m * noise).max(0.0) as f32
            } else {
                true_range as f32
            };
        }

        out.header.seq = self.scans;
        out.header.origin_scan_seq = self.scans;
        out.header.origin_scan_time_ns = stamp_ns;
        out.header.publish_time_ns = stamp_ns;
        out.angle_min_rad = self.angle_min_rad as f32;
        out.angle_increment_rad = self.angle_increment_rad as f32;
        out.range_min_m = self.spec.range_min_m as f32;
        out.range_max_m = self.spec.range_max_m as f32;
        out.scan_period_s = (1.0 / self.spec.rate_hz) as f32;
        out.sensor_x_m = self.mount.x_m as f32;
        out.sensor_y_m = self.mount.y_m as f32;
        out.sensor_yaw_rad = self.mount.yaw_rad as f32;
        out.beam_count = beams as u32;
        out.truncated_beams = 0;
        self.scans += 1;
    }

    /// Fills `true_ranges_m` with the nearest hit of each beam (`+inf` for none).
    fn cast_all(&mut self, sensor: &Pose2, shapes: &[Shape]) {
        let origin = sensor.position();
        self.true_ranges_m.fill(f64::INFINITY);
        for shape in shapes {
            if shape.distance_to(origin) > self.spec.range_max_m {
                continue;
            }
            let (start_rad, span_rad) = shape.angular_extent(origin);
            // One loop per kind of shape, so that the match is not in the loop.
            match *shape {
                Shape::Segment { from, to } => {
                    self.cast_beams(sensor, start_rad, span_rad, |dir| {
                        ray_segment(origin, dir, from, to)
                    })
                }
                Shape::Circle { center, radius } => {
                    self.cast_beams(sensor, start_rad, span_rad, |dir| {
                        ray_circle(origin, dir, center, radius)
                    })
                }
                Shape::Box { .. } => self.cast_beams(sensor, start_rad, span_rad, |dir| {
                    shape.ray_hit(origin, dir)
                }),
            }
        }
    }

    /// Casts the beams pointing within `span_rad` counter-clockwise of
    /// `start_rad` (world frame) with `hit`, keeping the nearest range of each.
    fn cast_beams(
        &mut self,
        sensor: &Pose2,
        start_rad: f64,
        span_rad: f64,
        hit: impl Fn(Vector2<f64>) -> Option<f64>,
    ) {
        let (sin, cos) = sensor.yaw_rad.sin_cos();
        let last = self.beam_dirs.len() as i64 - 1;
        let step = self.angle_increment_rad;
        let rel = (start_rad - sensor.yaw_rad - self.angle_min_rad).rem_euclid(TAU);
        // The extent may run past 2 pi back to the first beams.
        for lo in [rel, rel - TAU] {
            let first = ((lo / step).ceil() as i64 - 1).max(0);
            let last_in = (((lo + span_rad) / step).floor() as i64 + 1).min(last);
            for i in first..=last_in {
                let i = i as usize;
                let local = self.beam_dirs[i];
                let dir =
                    Vector2::new(cos * local.x - sin * local.y, sin * local.x + cos * local.y);
                if let Some(range) = hit(dir) {
                    let best = &mut self.true_ranges_m[i];
                    *best = best.min(range);
                }
            }
        }
    }
}

/// The number of beams before the next dropout, when each beam drops out
/// with `probability`: geometrically distributed, so one draw per dropout
/// replaces one draw per beam.
fn beams_to_dropout(rng: &mut ChaCha8Rng, probability: f64) -> u64 {
    if probability <= 0.0 {
        return u64::MAX;
    }
    let uniform = 1.0 - rng.random::<f64>(); // in (0, 1]
    // Both logarithms are <= 0; the cast saturates at u64::MAX.
    (uniform.ln() / (1.0 - probability).ln()).floor() as u64
}
