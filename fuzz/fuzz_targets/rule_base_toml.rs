//! Fuzzy rule-base files through `controller::fuzzy::FuzzyEngine::parse`: an
//! error or an engine, which must then evaluate any input (NaN included) to
//! a finite output within its output terms' values, never panic.

#![no_main]

use controller::fuzzy::FuzzyEngine;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let engine = match FuzzyEngine::parse(text, "fuzz.toml") {
        Ok(engine) => engine,
        Err(error) => {
            let _ = error.to_string();
            return;
        }
    };
    let values = engine.output_values();
    let lowest = values.iter().copied().fold(f64::INFINITY, f64::min);
    let highest = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut evaluation = engine.evaluation();
    for x in [f64::NAN, f64::NEG_INFINITY, -1.0e9, 0.0, 250.0, 500.0, 1.0e9, f64::INFINITY] {
        let inputs: Vec<f64> = (0..engine.input_count())
            .map(|i| {
                let (min, max) = engine.universe(i);
                if x.is_finite() && x.abs() < 1.0e6 { min + (max - min) * (x / 1000.0) } else { x }
            })
            .collect();
        let output = engine.evaluate(&inputs, &mut evaluation);
        assert!(output.is_finite(), "output {output} for {inputs:?}");
        assert!(
            output >= lowest - 1e-9 * lowest.abs().max(1.0)
                && output <= highest + 1e-9 * highest.abs().max(1.0),
            "output {output} outside [{lowest}, {highest}] for {inputs:?}"
        );
    }
});
