//! The fuzzy engine against a hand-written, fully inlined evaluation of the
//! same nine rules (issue 14: the general engine at most 1.2x, the compiled
//! paper rule base at most 1.05x). The baseline runs first and last, so a
//! drift of the machine during the run shows as two different baselines.
//!
//! Variants: `compiled` is the paper's rule base compiled to code (the
//! default configuration), `general` the same rule base from its tables as
//! a rule base loaded at run time gets them (the fixed-size tables of its
//! size class), `unbounded` the tables that rule bases beyond every size
//! class get. `evaluate` writes the memberships and strengths (as the
//! controller stage reads them), `output` only returns the output, as the
//! hand-written baseline does.
//!
//! After criterion's figures, the same variants in paired rounds (see
//! `paired_rounds`), whose ratios a changing load on the machine disturbs
//! less.
//!
//! `cargo bench -p controller --bench fuzzy`

use std::hint::black_box;
use std::time::Instant;

use controller::fuzzy::{Aggregation, AndOperator, FuzzyEngine, Kernel};
use criterion::{Criterion, criterion_group, criterion_main};

/// The paper's controller written out by hand: the partitions and the rule
/// table as constants, `min` as AND, `max` as aggregation, weighted average.
#[inline(always)]
fn paper_by_hand(
    distance_mm: f64,
    closing_mm_s: f64,
    min: impl Fn(f64, f64) -> f64,
    max: impl Fn(f64, f64) -> f64,
) -> f64 {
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

    let stop = max(min(low, closing), min(low, stationary));
    let very_slow = max(min(low, away), min(medium, closing));
    let slow = min(medium, stationary);
    let average = max(min(medium, away), min(high, closing));
    let fast = max(min(high, stationary), min(high, away));

    let numerator = 0.0 + stop * 0.0 + very_slow * 2.0 + slow * 4.0 + average * 5.0 + fast * 7.0;
    let denominator = 0.0 + stop + very_slow + slow + average + fast;
    if denominator > 0.0 {
        numerator / denominator
    } else {
        0.0
    }
}

/// [`paper_by_hand`] with `f64::min` and `f64::max` (which handle NaN).
#[inline(never)]
fn hand_written(distance_mm: f64, closing_mm_s: f64) -> f64 {
    paper_by_hand(distance_mm, closing_mm_s, f64::min, f64::max)
}

/// [`paper_by_hand`] with min and max as a plain compare and select, as
/// both engines now take them (memberships are never NaN): the baseline
/// without the NaN handling of `f64::min` and `f64::max`.
#[inline(never)]
fn hand_written_select(distance_mm: f64, closing_mm_s: f64) -> f64 {
    let min = |a: f64, b: f64| if a < b { a } else { b };
    let max = |a: f64, b: f64| if a > b { a } else { b };
    paper_by_hand(distance_mm, closing_mm_s, min, max)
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
    let compiled = FuzzyEngine::paper();
    assert_eq!(compiled.kernel(), Kernel::CompiledPaper);
    let general = FuzzyEngine::paper().general();
    assert_eq!(general.kernel(), Kernel::FixedSize);
    let unbounded = FuzzyEngine::paper().unbounded();
    assert_eq!(unbounded.kernel(), Kernel::General);
    for engine in [&compiled, &general, &unbounded] {
        let mut eval = engine.evaluation();
        for &(d, cl) in &points {
            let output = engine.evaluate(&[d, cl], &mut eval);
            assert_eq!(
                output.to_bits(),
                engine.output(&[d, cl]).to_bits(),
                "output alone differs at ({d}, {cl})"
            );
            assert!(
                (output - hand_written(d, cl)).abs() < 1e-12,
                "baseline disagrees at ({d}, {cl})"
            );
            assert!(
                (output - hand_written_select(d, cl)).abs() < 1e-12,
                "select baseline disagrees at ({d}, {cl})"
            );
        }
    }

    let mut group = c.benchmark_group("fuzzy_eval_64_points");
    let baseline = |b: &mut criterion::Bencher| {
        b.iter(|| {
            let mut sum = 0.0;
            for &(d, cl) in &points {
                sum += hand_written(black_box(d), black_box(cl));
            }
            sum
        })
    };
    group.bench_function("hand_written_baseline", baseline);
    group.bench_function("hand_written_select_baseline", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for &(d, cl) in &points {
                sum += hand_written_select(black_box(d), black_box(cl));
            }
            sum
        })
    });
    let product_sum = |engine: &FuzzyEngine| {
        engine
            .clone()
            .with_operators(AndOperator::Product, Aggregation::Sum)
    };
    let variants = [
        ("compiled_min_max", compiled.clone()),
        ("general_min_max", general.clone()),
        ("unbounded_min_max", unbounded.clone()),
        ("compiled_product_sum", product_sum(&compiled)),
        ("general_product_sum", product_sum(&general)),
        ("unbounded_product_sum", product_sum(&unbounded)),
    ];
    for (name, engine) in &variants {
        let mut eval = engine.evaluation();
        group.bench_function(format!("{name}_evaluate"), |b| {
            b.iter(|| {
                let mut sum = 0.0;
                for &(d, cl) in &points {
                    sum += engine.evaluate(&[black_box(d), black_box(cl)], &mut eval);
                }
                sum
            })
        });
    }
    for (name, engine) in &variants[..3] {
        group.bench_function(format!("{name}_output"), |b| {
            b.iter(|| {
                let mut sum = 0.0;
                for &(d, cl) in &points {
                    sum += engine.output(&[black_box(d), black_box(cl)]);
                }
                sum
            })
        });
    }
    group.bench_function("hand_written_baseline_again", baseline);
    group.finish();
    paired_rounds(&points, &variants);
}

/// Each variant's best time for the 64 points over many short rounds, all
/// variants taken in turn within every round (the baseline first and last
/// in each), printed with its ratio to the baseline. Criterion measures
/// each variant for seconds, one after the other, so on a machine shared
/// with other work the load can change between a variant and the
/// baseline; here every variant meets the same load, and the best round
/// is the one least disturbed.
fn paired_rounds(points: &[(f64, f64)], variants: &[(&str, FuzzyEngine)]) {
    const ROUNDS: usize = 4000;
    const REPEATS: u32 = 20;
    type Run<'a> = Box<dyn FnMut() -> f64 + 'a>;
    let mut runs: Vec<(String, Run)> = Vec::new();
    let baseline = || -> Run {
        Box::new(|| {
            let mut sum = 0.0;
            for &(d, cl) in points {
                sum += hand_written(black_box(d), black_box(cl));
            }
            sum
        })
    };
    runs.push(("hand_written_baseline".into(), baseline()));
    runs.push((
        "hand_written_select_baseline".into(),
        Box::new(|| {
            let mut sum = 0.0;
            for &(d, cl) in points {
                sum += hand_written_select(black_box(d), black_box(cl));
            }
            sum
        }),
    ));
    for (name, engine) in variants {
        let mut eval = engine.evaluation();
        runs.push((
            format!("{name}_evaluate"),
            Box::new(move || {
                let mut sum = 0.0;
                for &(d, cl) in points {
                    sum += engine.evaluate(&[black_box(d), black_box(cl)], &mut eval);
                }
                sum
            }),
        ));
    }
    for (name, engine) in &variants[..3] {
        runs.push((
            format!("{name}_output"),
            Box::new(move || {
                let mut sum = 0.0;
                for &(d, cl) in points {
                    sum += engine.output(&[black_box(d), black_box(cl)]);
                }
                sum
            }),
        ));
    }
    runs.push(("hand_written_baseline_again".into(), baseline()));

    let mut best = vec![f64::INFINITY; runs.len()];
    for _ in 0..ROUNDS {
        for ((_, run), best) in runs.iter_mut().zip(&mut best) {
            let start = Instant::now();
            let mut sum = 0.0;
            for _ in 0..REPEATS {
                sum += run();
            }
            black_box(sum);
            *best = best.min(start.elapsed().as_secs_f64() * 1e9 / f64::from(REPEATS));
        }
    }
    let reference = 0.5 * (best[0] + best[best.len() - 1]);
    println!(
        "\npaired rounds ({ROUNDS} rounds, every variant in each): best 64 evaluations, \
         ratio to the baseline (mean of first and last)"
    );
    for ((name, _), best) in runs.iter().zip(&best) {
        println!("  {name:32} {best:8.0} ns  {:5.2}x", best / reference);
    }
}

criterion_group!(benches, bench_fuzzy);
criterion_main!(benches);
