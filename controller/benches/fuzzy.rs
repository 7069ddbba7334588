//! The general fuzzy engine against a hand-written, fully inlined evaluation
//! of the same nine rules (the baseline of issue 2: at most 1.2x).
//!
//! `cargo bench -p controller --bench fuzzy`

use std::hint::black_box;

use controller::fuzzy::{Aggregation, AndOperator, FuzzyEngine};
use criterion::{Criterion, criterion_group, criterion_main};

/// The paper's controller written out by hand: the partitions and the rule
/// table as constants, min AND, max aggregation, weighted average.
#[inline(never)]
fn hand_written(distance_mm: f64, closing_mm_s: f64) -> f64 {
    if distance_mm.is_nan() || closing_mm_s.is_nan() {
        return 0.0;
    }
    let d = distance_mm.clamp(0.0, 1000.0);
    let c = closing_mm_s.clamp(-500.0, 500.0);
    let low = if d < 500.0 { (500.0 - d) / 500.0 } else { 0.0 };
    let medium = if d < 500.0 {
        d / 500.0
    } else {
        (1000.0 - d) / 500.0
    };
    let high = if d > 500.0 { (d - 500.0) / 500.0 } else { 0.0 };
    let away = if c < 0.0 { -c / 500.0 } else { 0.0 };
    let stationary = if c < 0.0 {
        (c + 500.0) / 500.0
    } else {
        (500.0 - c) / 500.0
    };
    let closing = if c > 0.0 { c / 500.0 } else { 0.0 };

    let stop = low.min(closing).max(low.min(stationary));
    let very_slow = low.min(away).max(medium.min(closing));
    let slow = medium.min(stationary);
    let average = medium.min(away).max(high.min(closing));
    let fast = high.min(stationary).max(high.min(away));

    let numerator = 0.0 + stop * 0.0 + very_slow * 2.0 + slow * 4.0 + average * 5.0 + fast * 7.0;
    let denominator = 0.0 + stop + very_slow + slow + average + fast;
    if denominator > 0.0 {
        numerator / denominator
    } else {
        0.0
    }
}

/// Inputs spread over the universes so every branch is taken.
fn inputs() -> Vec<(f64, f64)> {
    (0..64)
        .map(|i| {
            let d = (i as f64 * 137.0) % 1100.0 - 50.0;
            let c = (i as f64 * 71.0) % 1100.0 - 550.0;
            (d, c)
        })
        .collect()
}

fn bench_fuzzy(c: &mut Criterion) {
    let points = inputs();
    let engine = FuzzyEngine::paper();
    for &(d, cl) in &points {
        let mut eval = engine.evaluation();
        let general = engine.evaluate(&[d, cl], &mut eval);
        assert!(
            (general - hand_written(d, cl)).abs() < 1e-12,
            "baseline disagrees at ({d}, {cl})"
        );
    }

    let mut group = c.benchmark_group("fuzzy_eval_64_points");
    group.bench_function("hand_written_baseline", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for &(d, cl) in &points {
                sum += hand_written(black_box(d), black_box(cl));
            }
            sum
        })
    });
    for (name, and, agg) in [
        ("engine_min_max", AndOperator::Min, Aggregation::Max),
        ("engine_product_sum", AndOperator::Product, Aggregation::Sum),
    ] {
        let engine = FuzzyEngine::paper().with_operators(and, agg);
        let mut eval = engine.evaluation();
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut sum = 0.0;
                for &(d, cl) in &points {
                    sum += engine.evaluate(&[black_box(d), black_box(cl)], &mut eval);
                }
                sum
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_fuzzy);
criterion_main!(benches);
