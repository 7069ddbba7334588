//! Static cells (issue 9 item 2): a light grid in the odometry frame of
//! where returns have ended, and since when without a break. A cell hit
//! in every stretch of `static_cell_gap_s` for at least `static_cell_after_s`
//! holds static structure: a box's side, a wall end, a door frame. A
//! walker's surface passes through a cell in well under that time (a
//! 0.3 m wide walker at 0.2 m/s leaves it in 1.5 s), so walkers stay off
//! the static cells while they walk.
//!
//! Unlike [`super::static_map`], nothing is traced along the beams: one
//! cell per return is written and one per cluster point read, each in O(1)
//! (a torus of [`SIDE`] x [`SIDE`] cells, each knowing the world cell it
//! holds), so it costs little enough to be on by default. Sized once in
//! [`StaticCells::new`]; no allocation per scan.

use nalgebra::Point2;

use super::TrackingConfig;
use super::beams::{Beams, Frame, wrapping_span};
use super::torus::{NO_KEY, Torus};

/// Cells on a side of the torus: 256 at 0.1 m span 25.6 m, more than a
/// scan's diameter at the map's range; a cell reached again from farther
/// away starts afresh.
const SIDE: usize = 256;

#[derive(Debug, Clone, Copy)]
struct Cell {
    key: u64,
    /// Start of the current unbroken stretch of hits, s since the grid started.
    since_s: f32,
    /// Last hit, s since the grid started.
    last_s: f32,
}

const EMPTY: Cell = Cell {
    key: NO_KEY,
    since_s: 0.0,
    last_s: 0.0,
};

/// The grid and its clock.
#[derive(Debug, Clone)]
pub(super) struct StaticCells {
    grid: Torus<Cell>,
}

impl StaticCells {
    /// An empty grid with `config`'s cell size; with `static_cells` off it
    /// holds no cells and is never used.
    pub(super) fn new(config: &TrackingConfig) -> Self {
        Self {
            grid: Torus::new(config.static_cells, SIDE, config.map_cell_m, EMPTY),
        }
    }

    /// Forgets everything (the odometry frame changed).
    pub(super) fn clear(&mut self) {
        self.grid.clear();
    }

    /// Moves the clock on by `dt_s`.
    pub(super) fn advance(&mut self, dt_s: f64) {
        self.grid.advance(dt_s);
    }

    /// Where the world cell of `p` (odometry frame) is kept, and its key.
    fn slot(&self, p: Point2<f64>) -> (usize, u64) {
        self.grid.slot(self.grid.world_cell(p))
    }

    /// Whether the cell at `p` (odometry frame) holds static structure now.
    fn is_static(&self, p: Point2<f64>, config: &TrackingConfig) -> bool {
        let (index, key) = self.slot(p);
        let cell = &self.grid.cells[index];
        let now_s = self.grid.now_s as f32;
        cell.key == key
            && now_s - cell.last_s <= config.static_cell_gap_s as f32
            && cell.last_s - cell.since_s >= config.static_cell_after_s as f32
    }

    /// Fraction of the points of the cluster on beams `first ..` (`count`)
    /// that lie on static cells.
    pub(super) fn static_fraction(
        &self,
        beams: &Beams,
        first: usize,
        count: usize,
        frame: &Frame,
        config: &TrackingConfig,
    ) -> f64 {
        let (mut on_static, mut total) = (0usize, 0usize);
        for i in wrapping_span(first, count, beams.len())
            .into_iter()
            .flatten()
            .filter(|&i| beams.valid[i])
        {
            total += 1;
            on_static += usize::from(self.is_static(frame.local_to_parent(beams.point[i]), config));
        }
        on_static as f64 / total.max(1) as f64
    }

    /// Takes in the loaded scan: every valid return within `map_range_m`
    /// hits its cell.
    pub(super) fn update(&mut self, beams: &Beams, frame: &Frame, config: &TrackingConfig) {
        let now_s = self.grid.now_s as f32;
        let gap_s = config.static_cell_gap_s as f32;
        for i in
            (0..beams.len()).filter(|&i| beams.valid[i] && beams.range_m[i] <= config.map_range_m)
        {
            let (index, key) = self.slot(frame.local_to_parent(beams.point[i]));
            let cell = &mut self.grid.cells[index];
            if cell.key != key || now_s - cell.last_s > gap_s {
                *cell = Cell {
                    key,
                    since_s: now_s,
                    last_s: now_s,
                };
            } else {
                cell.last_s = now_s;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::RobotState;
    use ipc_types::{LaserScan, Zeroable};

    /// A scan of 21 beams 2 m ahead, its frame at the origin.
    fn scan_ahead() -> (Beams, Frame) {
        let mut scan = LaserScan::zeroed();
        scan.angle_min_rad = -0.1;
        scan.angle_increment_rad = 0.01;
        scan.range_min_m = 0.05;
        scan.range_max_m = 10.0;
        scan.set_ranges(&[2.0; 21]);
        let mut beams = Beams::new();
        beams.load(&scan);
        let frame = Frame::sensor_in_odom(&scan, &RobotState::default());
        (beams, frame)
    }

    #[test]
    fn a_cell_hit_without_a_break_for_long_enough_is_static() {
        let config = TrackingConfig {
            static_cells: true,
            ..TrackingConfig::default()
        };
        let mut cells = StaticCells::new(&config);
        let (beams, frame) = scan_ahead();
        let scans = (config.static_cell_after_s / 0.05).ceil() as usize;
        for k in 0..=scans {
            if k > 0 {
                cells.advance(0.05);
            }
            assert_eq!(
                cells.static_fraction(&beams, 0, 21, &frame, &config),
                0.0,
                "scan {k}"
            );
            cells.update(&beams, &frame, &config);
        }
        cells.advance(0.05);
        assert_eq!(cells.static_fraction(&beams, 0, 21, &frame, &config), 1.0);
    }

    #[test]
    fn a_break_longer_than_the_gap_starts_the_stretch_afresh() {
        let config = TrackingConfig {
            static_cells: true,
            ..TrackingConfig::default()
        };
        let mut cells = StaticCells::new(&config);
        let (beams, frame) = scan_ahead();
        for _ in 0..100 {
            cells.update(&beams, &frame, &config);
            cells.advance(0.05);
        }
        assert_eq!(cells.static_fraction(&beams, 0, 21, &frame, &config), 1.0);
        cells.advance(config.static_cell_gap_s + 0.1);
        assert_eq!(cells.static_fraction(&beams, 0, 21, &frame, &config), 0.0);
        cells.update(&beams, &frame, &config);
        cells.advance(0.05);
        assert_eq!(cells.static_fraction(&beams, 0, 21, &frame, &config), 0.0);
    }
}
