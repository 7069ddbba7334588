//! The local map of static points (issue 9 item 2, issue 13 item 1): a
//! grid in the odometry frame of what each cell was seen to be, hit (a
//! return ended in it) or free (a beam passed through it), with old evidence
//! fading. Laser people trackers keep such a map to tell what stands from
//! what walks while the sensor itself moves:
//!
//! - a cluster whose points lie on cells hit over many scans is structure
//!   (a wall end, a box, a door frame): it cannot start moving, however its
//!   centre slides as the robot drives past or a walker hides half of it;
//! - a cluster whose points lie on cells that beams passed through before
//!   is something that came into free space: a walker, found at once.
//!
//! The grid is a torus of `SIDE` x `SIDE` cells; each cell keeps the key of
//! the world cell it holds, so that a cell reached again from far away
//! starts afresh. Evidence decays with half life `map_half_life_s`, applied
//! lazily when a cell is read or written. Rays are traced to the return
//! less `map_ray_margin_m` (the end cells of a return are not free) and no
//! farther than `map_range_m`. Sized once in [`StaticMap::new`]; no
//! allocation per scan.

use nalgebra::Point2;

use super::TrackingConfig;
use super::beams::{Beams, Frame, wrapping_span};
use super::torus::{NO_KEY, Torus};

/// Cells on a side of the torus: 512 at 0.1 m span 51.2 m, twice the
/// longest traced ray plus the robot's travel between resets.
const SIDE: usize = 512;

/// What a cluster's points lie on.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Ground {
    /// Fraction of the points on cells that are static structure.
    pub(super) static_fraction: f64,
    /// Fraction of the points on cells that were seen free.
    pub(super) free_fraction: f64,
}

impl Ground {
    /// The ground of two clusters of `na` and `nb` beams taken together.
    pub(super) fn weighted(a: &Self, na: usize, b: &Self, nb: usize) -> Self {
        let n = (na + nb).max(1) as f64;
        let (wa, wb) = (na as f64 / n, nb as f64 / n);
        Self {
            static_fraction: wa * a.static_fraction + wb * b.static_fraction,
            free_fraction: wa * a.free_fraction + wb * b.free_fraction,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Cell {
    key: u64,
    hits: f32,
    free: f32,
    /// Time of the last update, s since the map started.
    time_s: f32,
}

const EMPTY: Cell = Cell {
    key: NO_KEY,
    hits: 0.0,
    free: 0.0,
    time_s: 0.0,
};

/// The grid and its settings.
#[derive(Debug, Clone)]
pub(super) struct StaticMap {
    grid: Torus<Cell>,
    decay_per_s: f64,
}

impl StaticMap {
    /// An empty map for `config`; with `static_map` off it holds no cells
    /// and is never used.
    pub(super) fn new(config: &TrackingConfig) -> Self {
        Self {
            grid: Torus::new(config.static_map, SIDE, config.map_cell_m, EMPTY),
            decay_per_s: std::f64::consts::LN_2 / config.map_half_life_s,
        }
    }

    /// Forgets everything (the odometry frame changed).
    pub(super) fn clear(&mut self) {
        self.grid.clear();
    }

    /// Moves the map's clock on by `dt_s`.
    pub(super) fn advance(&mut self, dt_s: f64) {
        self.grid.advance(dt_s);
    }

    /// The cell at world cell `c`, its evidence decayed to now; `None` if never seen.
    fn read(&self, c: (i64, i64)) -> Option<(f64, f64)> {
        let (index, key) = self.grid.slot(c);
        let cell = &self.grid.cells[index];
        (cell.key == key).then(|| {
            let fade = (-(self.grid.now_s - f64::from(cell.time_s)) * self.decay_per_s).exp();
            (f64::from(cell.hits) * fade, f64::from(cell.free) * fade)
        })
    }

    fn add(&mut self, c: (i64, i64), hits: f64, free: f64) {
        let now_s = self.grid.now_s;
        let decay_per_s = self.decay_per_s;
        let (index, key) = self.grid.slot(c);
        let cell = &mut self.grid.cells[index];
        if cell.key != key {
            *cell = Cell { key, ..EMPTY };
            cell.time_s = now_s as f32;
        }
        let fade = (-(now_s - f64::from(cell.time_s)) * decay_per_s).exp();
        cell.hits = (f64::from(cell.hits) * fade + hits) as f32;
        cell.free = (f64::from(cell.free) * fade + free) as f32;
        cell.time_s = now_s as f32;
    }

    /// What the points of the cluster on beams `first ..` (`count`) lie on.
    pub(super) fn ground(
        &self,
        beams: &Beams,
        first: usize,
        count: usize,
        frame: &Frame,
        config: &TrackingConfig,
    ) -> Ground {
        let (mut on_static, mut on_free, mut total) = (0usize, 0usize, 0usize);
        for i in wrapping_span(first, count, beams.len())
            .into_iter()
            .flatten()
        {
            if !beams.valid[i] {
                continue;
            }
            total += 1;
            let cell = self.grid.world_cell(frame.local_to_parent(beams.point[i]));
            if let Some((hits, free)) = self.read(cell) {
                if hits >= config.map_static_hits && hits >= free {
                    on_static += 1;
                } else if free >= config.map_free_passes && hits <= 0.25 * free {
                    on_free += 1;
                }
            }
        }
        let n = total.max(1) as f64;
        Ground {
            static_fraction: on_static as f64 / n,
            free_fraction: on_free as f64 / n,
        }
    }

    /// Takes in the loaded scan: a hit at every return, free cells along
    /// every beam up to it.
    pub(super) fn update(&mut self, beams: &Beams, frame: &Frame, config: &TrackingConfig) {
        let origin = frame.local_to_parent(Point2::origin());
        let step_m = self.grid.cell_m();
        for i in 0..beams.len() {
            let valid = beams.valid[i];
            let range_m = beams.range_m[i];
            if valid && range_m <= config.map_range_m {
                let end = frame.local_to_parent(beams.point[i]);
                self.add(self.grid.world_cell(end), 1.0, 0.0);
            }
            // A beam with no return says nothing reliable about free space.
            if !valid {
                continue;
            }
            let free_to_m = (range_m - config.map_ray_margin_m).min(config.map_range_m);
            if free_to_m <= 0.0 {
                continue;
            }
            let end = frame.local_to_parent(beams.point[i]);
            let direction = (end - origin) / range_m;
            let mut last = None;
            let mut s = 0.5 * step_m;
            while s < free_to_m {
                let cell = self.grid.world_cell(origin + direction * s);
                if last != Some(cell) {
                    self.add(cell, 0.0, 1.0);
                    last = Some(cell);
                }
                s += step_m;
            }
        }
    }
}
