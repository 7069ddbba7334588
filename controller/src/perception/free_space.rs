//! The free space for the steering (ALGORITHM.md section 3, built here): the
//! measured ranges, with each moving obstacle moved from where it was seen to
//! where it is predicted to be.

use ipc_types::{FreeSpace, LaserScan};
use nalgebra::Point2;

use super::beams::{Beams, wrapping_span};

/// Starts the free space of `scan`: its geometry, and per beam the measured
/// range, or `range_max` where the beam has no valid return.
pub(super) fn measured(free: &mut FreeSpace, scan: &LaserScan, beams: &Beams) {
    let n = beams.len();
    free.angle_min_rad = scan.angle_min_rad;
    free.angle_increment_rad = scan.angle_increment_rad;
    free.range_max_m = scan.range_max_m;
    free.beam_count = n as u32;
    free.sensor_x_m = scan.sensor_x_m;
    free.sensor_y_m = scan.sensor_y_m;
    free.sensor_yaw_rad = scan.sensor_yaw_rad;
    free.reserved = 0;
    for ((free_m, &range_m), &valid) in free.free_range_m[..n]
        .iter_mut()
        .zip(scan.ranges())
        .zip(&beams.valid[..n])
    {
        *free_m = if valid { range_m } else { scan.range_max_m };
    }
}

/// An empty free space (for a scan that could not be used); the ranges
/// behind the zero count are left as they were.
pub(super) fn empty(free: &mut FreeSpace) {
    free.angle_min_rad = 0.0;
    free.angle_increment_rad = 0.0;
    free.range_max_m = 0.0;
    free.beam_count = 0;
    free.sensor_x_m = 0.0;
    free.sensor_y_m = 0.0;
    free.sensor_yaw_rad = 0.0;
    free.reserved = 0;
}

/// Frees the beams `first_beam ..` (`beam_count` of them, across the seam of a
/// full turn) where a moving obstacle was seen: it will not be there.
pub(super) fn clear(free: &mut FreeSpace, first_beam: usize, beam_count: usize) {
    let n = free.beam_count as usize;
    for span in wrapping_span(first_beam, beam_count, n) {
        free.free_range_m[span].fill(free.range_max_m);
    }
}

/// Draws a disc of `radius_m` at `center` (sensor frame) into the free space,
/// testing only the beams within its angular span.
pub(super) fn draw_disc(free: &mut FreeSpace, beams: &Beams, center: Point2<f64>, radius_m: f64) {
    let n = free.beam_count as usize;
    let distance_sq = center.coords.norm_squared();
    let radius_sq = radius_m * radius_m;
    if distance_sq <= radius_sq {
        // The sensor is inside the predicted obstacle: nothing is free.
        free.free_range_m[..n].fill(0.0);
        return;
    }
    let bearing_rad = center.y.atan2(center.x);
    let half_width_rad = (radius_m / distance_sq.sqrt()).asin();
    beams.for_each_near(bearing_rad, half_width_rad, |i| {
        let (cos, sin) = beams.direction(i);
        let along = center.x * cos + center.y * sin;
        let discriminant = along * along - (distance_sq - radius_sq);
        if along > 0.0 && discriminant >= 0.0 {
            let hit_m = (along - discriminant.sqrt()) as f32;
            if hit_m < free.free_range_m[i] {
                free.free_range_m[i] = hit_m;
            }
        }
    });
}
