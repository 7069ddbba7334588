//! The collector's figures as Prometheus text exposition format 0.0.4
//! ("Exposition formats", Prometheus documentation, text format 0.0.4).
//!
//! Three families:
//!
//! - `dodger_latency_seconds`, a `histogram`: per row (`name`, `measure`)
//!   the cumulative counts at [`BUCKET_BOUNDS_S`], `+Inf`, `_sum` and
//!   `_count`, so a server can aggregate and take its own quantiles;
//! - `dodger_latency_quantiles_seconds`, a `summary`: the HDR histogram's
//!   own quantiles (0.5, 0.9, 0.99, 0.999 and 1, the largest), which are
//!   finer than any bucket layout;
//! - `dodger_events_total`, a `counter` per service and event.
//!
//! Both latency families are cumulative since the monitor started.

use std::fmt::Write as _;

use crate::{Collector, Report};

/// Upper bounds of the histogram buckets, seconds (`+Inf` follows).
pub const BUCKET_BOUNDS_S: [f64; 16] = [
    10e-6, 20e-6, 50e-6, 100e-6, 200e-6, 500e-6, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3, 50e-3, 100e-3,
    200e-3, 500e-3, 1.0,
];

/// The quantiles of the summary family with the report's value for each.
fn summary_quantiles(row: &crate::Row) -> [(&'static str, f64); 5] {
    [
        ("0.5", row.p50_us),
        ("0.9", row.p90_us),
        ("0.99", row.p99_us),
        ("0.999", row.p999_us),
        ("1", row.max_us),
    ]
}

/// The text the endpoint serves: histograms from `collector`, quantiles and
/// counters from `report` (which `collector` made).
pub fn render(collector: &Collector, report: &Report) -> String {
    let mut out = String::with_capacity(16 * 1024);
    let bounds_ns = BUCKET_BOUNDS_S.map(|s| (s * 1e9).round() as u64);

    out.push_str(
        "# HELP dodger_latency_seconds Latency and timing of the service set since the monitor started.\n\
         # TYPE dodger_latency_seconds histogram\n",
    );
    for ((name, measure), h) in &collector.histograms {
        let labels = format!(
            "name=\"{}\",measure=\"{}\"",
            escape_label(name),
            measure.key()
        );
        // Each recorded value counts by the low end of its HDR bucket
        // (within the histogram's 0.1 %), so a value recorded exactly at a
        // bound falls in that bound's bucket.
        let mut cumulative = [0u64; BUCKET_BOUNDS_S.len()];
        for value in h.iter_recorded() {
            let low_ns = h.lowest_equivalent(value.value_iterated_to());
            if let Some(first) = bounds_ns.iter().position(|&b| low_ns <= b) {
                for count in &mut cumulative[first..] {
                    *count += u64::from(value.count_at_value());
                }
            }
        }
        for (bound_s, count) in BUCKET_BOUNDS_S.iter().zip(cumulative) {
            let _ = writeln!(
                out,
                "dodger_latency_seconds_bucket{{{labels},le=\"{}\"}} {count}",
                number(*bound_s)
            );
        }
        let _ = writeln!(
            out,
            "dodger_latency_seconds_bucket{{{labels},le=\"+Inf\"}} {}",
            h.len()
        );
        let sum_s = h.mean() * h.len() as f64 * 1e-9;
        let _ = writeln!(
            out,
            "dodger_latency_seconds_sum{{{labels}}} {}",
            number(sum_s)
        );
        let _ = writeln!(out, "dodger_latency_seconds_count{{{labels}}} {}", h.len());
    }

    out.push_str(
        "# HELP dodger_latency_quantiles_seconds Quantiles of the same latencies, from the HDR histograms (3 significant digits).\n\
         # TYPE dodger_latency_quantiles_seconds summary\n",
    );
    for row in &report.rows {
        let labels = format!(
            "name=\"{}\",measure=\"{}\"",
            escape_label(&row.name),
            row.measure.key()
        );
        for (quantile, value_us) in summary_quantiles(row) {
            let _ = writeln!(
                out,
                "dodger_latency_quantiles_seconds{{{labels},quantile=\"{quantile}\"}} {}",
                number(value_us * 1e-6)
            );
        }
        let sum_s = row.mean_us * row.count as f64 * 1e-6;
        let _ = writeln!(
            out,
            "dodger_latency_quantiles_seconds_sum{{{labels}}} {}",
            number(sum_s)
        );
        let _ = writeln!(
            out,
            "dodger_latency_quantiles_seconds_count{{{labels}}} {}",
            row.count
        );
    }

    out.push_str(
        "# HELP dodger_events_total Events of the service set, summed over each service's restarts.\n\
         # TYPE dodger_events_total counter\n",
    );
    for (service, c) in &report.counters {
        let service = escape_label(service);
        for (event, value) in [
            ("cycles", c.cycles),
            ("overruns", c.overruns),
            ("deadline_misses", c.deadline_misses),
            ("watchdog_stops", c.watchdog_stops),
            ("restarts", c.restarts),
            ("truncations", c.truncations),
            ("input_gaps", c.input_gaps),
            ("log_drops", c.log_drops),
            ("timing_messages_missed", c.timing_messages_missed),
        ] {
            let _ = writeln!(
                out,
                "dodger_events_total{{service=\"{service}\",event=\"{event}\"}} {value}"
            );
        }
    }
    out
}

/// A sample value or `le` bound as the format spells it (`+Inf`, `NaN`).
fn number(value: f64) -> String {
    if value.is_nan() {
        "NaN".to_string()
    } else if value == f64::INFINITY {
        "+Inf".to_string()
    } else if value == f64::NEG_INFINITY {
        "-Inf".to_string()
    } else {
        format!("{value}")
    }
}

/// A label value with backslash, double quote and line feed escaped.
fn escape_label(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for c in value.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_values_escape_backslash_quote_and_line_feed() {
        assert_eq!(escape_label("a\\b\"c\nd"), "a\\\\b\\\"c\\nd");
    }

    #[test]
    fn infinite_and_missing_values_use_the_formats_spelling() {
        assert_eq!(number(f64::INFINITY), "+Inf");
        assert_eq!(number(f64::NEG_INFINITY), "-Inf");
        assert_eq!(number(f64::NAN), "NaN");
        assert_eq!(number(0.00001), "0.00001");
    }
}
