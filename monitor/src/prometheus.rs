//! The figures in the Prometheus text exposition format, served over HTTP
//! by a small thread (the monitor's loop only swaps in new text once a
//! second). Bound to the configured address, 127.0.0.1 in the examples:
//! nothing listens on other interfaces unless configured so.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};

use super::{MonitorError, Report};

/// A running endpoint.
pub struct Endpoint {
    text: Arc<Mutex<String>>,
}

impl Endpoint {
    /// Binds `address` and starts serving.
    pub fn open(address: &str) -> Result<Self, MonitorError> {
        let listener = TcpListener::bind(address).map_err(|e| MonitorError::Endpoint {
            address: address.to_string(),
            reason: e.to_string(),
        })?;
        let text = Arc::new(Mutex::new(String::new()));
        let shared = Arc::clone(&text);
        std::thread::Builder::new()
            .name("prometheus".into())
            .spawn(move || {
                for stream in listener.incoming().flatten() {
                    let mut stream = stream;
                    let mut request = [0u8; 1024];
                    let _ = stream.read(&mut request);
                    let body = shared.lock().map(|t| t.clone()).unwrap_or_default();
                    let _ = write!(
                        stream,
                        "HTTP/1.0 200 OK\r\nContent-Type: text/plain; version=0.0.4\r\nContent-Length: {}\r\n\r\n{body}",
                        body.len()
                    );
                }
            })
            .map_err(|e| MonitorError::Endpoint {
                address: address.to_string(),
                reason: e.to_string(),
            })?;
        Ok(Self { text })
    }

    /// Replaces the served figures with those of `report`.
    pub fn update(&self, report: &Report) {
        if let Ok(mut text) = self.text.lock() {
            *text = exposition(report);
        }
    }
}

/// The report in the text exposition format.
pub fn exposition(report: &Report) -> String {
    let mut out = String::from(
        "# HELP dodger_latency_us Latency and timing quantiles of the service set, microseconds.\n\
         # TYPE dodger_latency_us gauge\n",
    );
    for row in &report.rows {
        let measure = serde_json::to_value(row.measure)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        for (quantile, value) in [
            ("0.5", row.p50_us),
            ("0.9", row.p90_us),
            ("0.99", row.p99_us),
            ("0.999", row.p999_us),
            ("1", row.max_us),
        ] {
            out.push_str(&format!(
                "dodger_latency_us{{name=\"{}\",measure=\"{measure}\",quantile=\"{quantile}\"}} {value}\n",
                row.name
            ));
        }
    }
    out.push_str("# HELP dodger_events_total Counters of the service set.\n# TYPE dodger_events_total counter\n");
    for (service, c) in &report.counters {
        for (event, value) in [
            ("overruns", c.overruns),
            ("deadline_misses", c.deadline_misses),
            ("watchdog_stops", c.watchdog_stops),
            ("restarts", c.restarts),
            ("truncations", c.truncations),
            ("input_gaps", c.input_gaps),
            ("log_drops", c.log_drops),
        ] {
            out.push_str(&format!(
                "dodger_events_total{{service=\"{service}\",event=\"{event}\"}} {value}\n"
            ));
        }
    }
    out
}
