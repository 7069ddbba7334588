//! The grid both static maps are kept in: a torus of `side` x `side` cells
//! of `cell_m` over the odometry plane, each cell keeping the key of the
//! world cell it holds, so that a cell reached again from far away is told
//! apart and starts afresh, and the clock the cells are stamped by. Sized
//! once in [`Torus::new`]; no allocation afterwards.

use nalgebra::Point2;

/// A key no world cell has.
pub(super) const NO_KEY: u64 = u64::MAX;

/// Cells of type `C` on a torus, and the time of the current scan.
#[derive(Debug, Clone)]
pub(super) struct Torus<C> {
    /// The cells, row-major by world cell index modulo the side.
    pub(super) cells: Vec<C>,
    /// What a cell holding nothing is.
    empty: C,
    side: usize,
    cell_m: f64,
    /// Time of the current scan, s since the grid started.
    pub(super) now_s: f64,
}

impl<C: Copy> Torus<C> {
    /// A torus of `side` x `side` empty cells of `cell_m`, or of none when
    /// it is not `enabled` (it is then never read).
    pub(super) fn new(enabled: bool, side: usize, cell_m: f64, empty: C) -> Self {
        let count = if enabled { side * side } else { 0 };
        Self {
            cells: vec![empty; count],
            empty,
            side,
            cell_m,
            now_s: 0.0,
        }
    }

    /// Forgets everything (the odometry frame changed).
    pub(super) fn clear(&mut self) {
        self.cells.fill(self.empty);
        self.now_s = 0.0;
    }

    /// Moves the clock on by `dt_s`.
    pub(super) fn advance(&mut self, dt_s: f64) {
        self.now_s += dt_s;
    }

    /// The size of a cell, m.
    pub(super) fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// The world cell of `p` (odometry frame).
    pub(super) fn world_cell(&self, p: Point2<f64>) -> (i64, i64) {
        (
            (p.x / self.cell_m).floor() as i64,
            (p.y / self.cell_m).floor() as i64,
        )
    }

    /// Where world cell `(ix, iy)` is kept, and its key.
    pub(super) fn slot(&self, (ix, iy): (i64, i64)) -> (usize, u64) {
        let side = self.side as i64;
        let index = ix.rem_euclid(side) as usize * self.side + iy.rem_euclid(side) as usize;
        let key = ((ix as u64) << 32) ^ (iy as u32 as u64);
        (index, key)
    }
}
