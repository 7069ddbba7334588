//! The fuzzy control surface as a heat map with contour lines, as MATLAB's
//! `gensurf` shows it: distance on x, closing speed on y, output as colour.

use anyhow::Result;
use controller::fuzzy::FuzzyEngine;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, heat_colour, plot_error};

/// Cells per axis of the heat map.
const RESOLUTION: usize = 150;

/// The output of a two-input rule base sampled on a grid over its universes.
pub struct Surface {
    title: String,
    x_label: String,
    y_label: String,
    x_range: (f64, f64),
    y_range: (f64, f64),
    /// Row-major, `RESOLUTION + 1` samples per axis, y outer.
    values: Vec<f64>,
    value_range: (f64, f64),
}

impl Surface {
    /// Samples `engine` (which must have two inputs) over its universes.
    pub fn sample(engine: &FuzzyEngine, title: &str) -> Self {
        let x_range = engine.universe(0);
        let y_range = engine.universe(1);
        let mut eval = engine.evaluation();
        let n = RESOLUTION + 1;
        let at = |range: (f64, f64), i: usize| {
            range.0 + (range.1 - range.0) * i as f64 / RESOLUTION as f64
        };
        let mut values = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                values.push(engine.evaluate(&[at(x_range, i), at(y_range, j)], &mut eval));
            }
        }
        let outputs = engine.output_values();
        let value_range = (
            outputs.iter().copied().fold(f64::INFINITY, f64::min),
            outputs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        Self {
            title: title.to_string(),
            x_label: engine.input_name(0).to_string(),
            y_label: engine.input_name(1).to_string(),
            x_range,
            y_range,
            values,
            value_range,
        }
    }

    /// Sets the axis labels (with units).
    pub fn with_labels(mut self, x_label: &str, y_label: &str) -> Self {
        self.x_label = x_label.to_string();
        self.y_label = y_label.to_string();
        self
    }

    fn value(&self, i: usize, j: usize) -> f64 {
        self.values[j * (RESOLUTION + 1) + i]
    }

    fn normalised(&self, v: f64) -> f64 {
        let (lo, hi) = self.value_range;
        if hi > lo { (v - lo) / (hi - lo) } else { 0.0 }
    }
}

impl Figure for Surface {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (width, _) = root.dim_in_pixel();
        let (plot_area, bar_area) = root.split_horizontally(width.saturating_sub(110));
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(plot_error)?;

        let step_x = (self.x_range.1 - self.x_range.0) / RESOLUTION as f64;
        let step_y = (self.y_range.1 - self.y_range.0) / RESOLUTION as f64;
        chart
            .draw_series((0..RESOLUTION).flat_map(|j| {
                (0..RESOLUTION).map(move |i| {
                    let v = (self.value(i, j)
                        + self.value(i + 1, j)
                        + self.value(i, j + 1)
                        + self.value(i + 1, j + 1))
                        / 4.0;
                    let x = self.x_range.0 + i as f64 * step_x;
                    let y = self.y_range.0 + j as f64 * step_y;
                    Rectangle::new(
                        [(x, y), (x + step_x, y + step_y)],
                        heat_colour(self.normalised(v)).filled(),
                    )
                })
            }))
            .map_err(plot_error)?;

        // Contour lines at every whole unit of output.
        let (lo, hi) = self.value_range;
        let thresholds: Vec<f64> = ((lo.ceil() as i64)..=(hi.floor() as i64))
            .map(|t| t as f64)
            .filter(|&t| t > lo && t < hi)
            .collect();
        let lines = contour::ContourBuilder::new(RESOLUTION + 1, RESOLUTION + 1, true)
            .x_origin(self.x_range.0)
            .y_origin(self.y_range.0)
            .x_step(step_x)
            .y_step(step_y)
            .lines(&self.values, &thresholds)
            .map_err(plot_error)?;
        // The builder returns closed rings that run along the border of the
        // grid where the level leaves it; only the inner parts are contours.
        let on_border = |x: f64, y: f64| {
            let eps_x = step_x * 0.51;
            let eps_y = step_y * 0.51;
            x <= self.x_range.0 + eps_x
                || x >= self.x_range.0 + RESOLUTION as f64 * step_x - eps_x
                || y <= self.y_range.0 + eps_y
                || y >= self.y_range.0 + RESOLUTION as f64 * step_y - eps_y
        };
        for line in &lines {
            for ring in &line.geometry().0 {
                let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for c in &ring.0 {
                    if on_border(c.x, c.y) {
                        pieces.push(Vec::new());
                    } else if let Some(piece) = pieces.last_mut() {
                        piece.push((c.x, c.y));
                    }
                }
                for piece in pieces.iter().filter(|p| p.len() > 1) {
                    chart
                        .draw_series(LineSeries::new(
                            piece.iter().copied(),
                            BLACK.stroke_width(1),
                        ))
                        .map_err(plot_error)?;
                    if piece.len() > 10 {
                        let (x, y) = piece[piece.len() / 2];
                        chart
                            .draw_series(std::iter::once(Text::new(
                                format!("{}", line.threshold()),
                                (x, y),
                                ("sans-serif", 13).into_font().color(&WHITE),
                            )))
                            .map_err(plot_error)?;
                    }
                }
            }
        }

        // The colour bar.
        let mut bar = ChartBuilder::on(&bar_area)
            .margin_top(55)
            .margin_bottom(60)
            .margin_right(45)
            .right_y_label_area_size(40)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(plot_error)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style(("sans-serif", 14))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(plot_error)?;
        let steps = 100;
        bar.draw_series((0..steps).map(|k| {
            let v0 = lo + (hi - lo) * k as f64 / steps as f64;
            let v1 = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, v0), (1.0, v1)],
                heat_colour(self.normalised((v0 + v1) / 2.0)).filled(),
            )
        }))
        .map_err(plot_error)?;
        Ok(())
    }
}
