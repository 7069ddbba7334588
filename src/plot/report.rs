//! The monitor report's figures: the latency distribution of every hop
//! (HDR style: latency against percentile, the tail spread out to the
//! right), and each service's wake-up lateness over the run.

use anyhow::Result;
use monitor::{Measure, Report};
use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{Figure, plot_error};

/// Latency against percentile for the hops and sensor-to-actuator.
pub struct LatencyFigure<'a> {
    report: &'a Report,
}

impl<'a> LatencyFigure<'a> {
    /// The figure of `report`.
    pub fn new(report: &'a Report) -> Self {
        Self { report }
    }
}

/// Position of a quantile on an HDR axis: the number of nines, so 0.9 is
/// at 1, 0.99 at 2, 0.999 at 3.
fn nines(q: f64) -> f64 {
    -(1.0 - q).max(1e-6).log10()
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Both figures' chart: a linear x axis, a logarithmic µs axis.
type LogChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, LogCoord<f64>>>;

/// Draws `points` as a line of `colour`, named `label` in the legend.
fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut LogChart<'a, DB>,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    label: String,
) -> Result<()> {
    chart
        .draw_series(LineSeries::new(points, colour.stroke_width(2)))
        .map_err(plot_error)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    Ok(())
}

/// Draws the legend at `position`.
fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut LogChart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(plot_error)
}

impl Figure for LatencyFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let rows: Vec<_> = self
            .report
            .rows
            .iter()
            .filter(|r| matches!(r.measure, Measure::HopLatency | Measure::SensorToActuator))
            .filter(|r| r.count > 0)
            .collect();
        let max_us = rows.iter().map(|r| r.max_us).fold(10.0_f64, f64::max);
        let mut chart = ChartBuilder::on(root)
            .caption("Latency distribution per hop", ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..5.0, (1.0..max_us * 1.5).log_scale())
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency (µs)")
            .x_label_formatter(&|v| {
                let q = 1.0 - 10f64.powf(-v);
                format!("{:.3}", q * 100.0)
                    .trim_end_matches('0')
                    .trim_end_matches('.')
                    .to_string()
                    + "%"
            })
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(plot_error)?;
        for (i, row) in rows.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let label = match row.measure {
                Measure::SensorToActuator => "sensor-to-actuator".to_string(),
                _ => row.name.clone(),
            };
            let points: Vec<(f64, f64)> = row
                .distribution
                .iter()
                .map(|&(q, us)| (nines(q).min(5.0), us.max(1.0)))
                .collect();
            let label = format!("{label} ({} samples)", row.count);
            draw_line(&mut chart, points, colour, label)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// The largest wake-up lateness of each second, per service.
pub struct LatenessFigure<'a> {
    report: &'a Report,
}

impl<'a> LatenessFigure<'a> {
    /// The figure of `report`.
    pub fn new(report: &'a Report) -> Self {
        Self { report }
    }
}

impl Figure for LatenessFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let timeline = &self.report.lateness_timeline_us;
        let seconds = timeline.values().map(Vec::len).max().unwrap_or(1).max(1);
        let max_us = timeline
            .values()
            .flatten()
            .copied()
            .fold(10.0_f64, f64::max);
        let mut chart = ChartBuilder::on(root)
            .caption(
                "Wake-up lateness over the run (largest per second)",
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..seconds as f64, (1.0..max_us * 1.5).log_scale())
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("time since the monitor started (s)")
            .y_desc("lateness (µs)")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(plot_error)?;
        for (i, (service, values)) in timeline.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let points: Vec<(f64, f64)> = values
                .iter()
                .enumerate()
                .map(|(s, &us)| (s as f64 + 0.5, us.max(1.0)))
                .collect();
            draw_line(&mut chart, points, colour, service.clone())?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

#[cfg(test)]
mod tests {
    use super::nines;

    #[test]
    fn the_hdr_axis_counts_nines() {
        assert!((nines(0.9) - 1.0).abs() < 1e-9);
        assert!((nines(0.999) - 3.0).abs() < 1e-9);
        assert_eq!(nines(1.0), 6.0);
    }
}
