//! The compiled paper rule base: generated from `paper.toml` as it is
//! today, chosen for that rule base only (and so by the default
//! configuration), and equal to the general engine (both its fixed-size
//! tables and its unbounded ones) to 1e-12 on a dense grid and on random
//! points, for every operator variant.

use std::path::Path;

use controller::fuzzy::codegen::rust_module;
use controller::fuzzy::{Aggregation, AndOperator, FuzzyEngine, Kernel, PAPER_RULE_BASE};
use controller::pipeline::{ControllerConfig, Pipeline};
use controller::robot::RobotParams;
use controller::velocity::FuzzyConfig;
use nalgebra::Point2;
use proptest::prelude::*;

const COMPILED_PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/src/fuzzy/compiled_paper.rs");

fn variants() -> [(AndOperator, Aggregation); 4] {
    [
        (AndOperator::Min, Aggregation::Max),
        (AndOperator::Min, Aggregation::Sum),
        (AndOperator::Product, Aggregation::Max),
        (AndOperator::Product, Aggregation::Sum),
    ]
}

/// The paper's rule base with `variant`'s operators: compiled, then from
/// its tables as a rule base loaded at run time gets them (the fixed-size
/// ones), then from the unbounded tables.
fn engines(variant: (AndOperator, Aggregation)) -> [FuzzyEngine; 3] {
    let compiled = FuzzyEngine::paper().with_operators(variant.0, variant.1);
    assert_eq!(compiled.kernel(), Kernel::CompiledPaper);
    let general = compiled.clone().general();
    assert_eq!(general.kernel(), Kernel::FixedSize);
    let unbounded = compiled.clone().unbounded();
    assert_eq!(unbounded.kernel(), Kernel::General);
    [compiled, general, unbounded]
}

/// The compiled engine and each of the others on one point: outputs
/// (of `evaluate` and of `output`), memberships and strengths all within
/// 1e-12.
fn agree(engines: &[FuzzyEngine; 3], d: f64, c: f64) -> Result<(), String> {
    let [compiled, rest @ ..] = engines;
    for general in rest {
        agree_pair(compiled, general, d, c)?;
    }
    Ok(())
}

fn agree_pair(compiled: &FuzzyEngine, general: &FuzzyEngine, d: f64, c: f64) -> Result<(), String> {
    let (and, aggregation) = (compiled.and_operator(), compiled.aggregation());
    let (mut a, mut b) = (compiled.evaluation(), general.evaluation());
    let out_a = compiled.evaluate(&[d, c], &mut a);
    let out_b = general.evaluate(&[d, c], &mut b);
    let close = |x: &[f64], y: &[f64]| {
        x.len() == y.len() && x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-12)
    };
    let (only_a, only_b) = (compiled.output(&[d, c]), general.output(&[d, c]));
    if (out_a - out_b).abs() <= 1e-12
        && only_a.to_bits() == out_a.to_bits()
        && only_b.to_bits() == out_b.to_bits()
        && close(a.memberships(), b.memberships())
        && close(a.strengths(), b.strengths())
        && a.fault() == b.fault()
    {
        Ok(())
    } else {
        Err(format!(
            "{and:?}/{aggregation:?} at ({d}, {c}): compiled {out_a} ({only_a}) {:?} {:?}, {:?} {out_b} ({only_b}) {:?} {:?}",
            a.memberships(),
            a.strengths(),
            general.kernel(),
            b.memberships(),
            b.strengths()
        ))
    }
}

#[test]
fn the_compiled_paper_module_is_generated_from_paper_toml() {
    let expected = rust_module(&FuzzyEngine::paper(), "controller/fuzzy/paper.toml");
    let actual = std::fs::read_to_string(COMPILED_PAPER).unwrap_or_default();
    if actual != expected {
        std::fs::write(COMPILED_PAPER, &expected).expect("rewrite the compiled module");
        panic!("{COMPILED_PAPER} was stale and is rewritten: build again");
    }
}

#[test]
fn the_compiled_and_the_general_engine_agree_on_a_dense_grid() {
    // Every 2.5 mm and 2.5 mm/s across the universes and 100 beyond them
    // (every corner, every kink of the surface, the clamping), and the
    // faults.
    for variant in variants() {
        let engines = engines(variant);
        for i in 0..=480 {
            let d = -100.0 + 2.5 * i as f64;
            for j in 0..=480 {
                let c = -600.0 + 2.5 * j as f64;
                agree(&engines, d, c).unwrap();
            }
        }
        for (d, c) in [
            (f64::NAN, 0.0),
            (0.0, f64::NAN),
            (f64::INFINITY, f64::NEG_INFINITY),
            (-0.0, -0.0),
            (1e300, -1e300),
        ] {
            agree(&engines, d, c).unwrap();
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn the_compiled_and_the_general_engine_agree_on_random_points(
        d in -2000.0..3000.0f64,
        c in -2000.0..2000.0f64,
        variant in 0usize..4,
    ) {
        let engines = engines(variants()[variant]);
        let agreed = agree(&engines, d, c);
        prop_assert!(agreed.is_ok(), "{:?}", agreed);
    }
}

#[test]
fn a_file_with_the_papers_numbers_runs_compiled_and_any_other_runs_its_tables() {
    let renamed = PAPER_RULE_BASE.replace("\"fast\"", "\"quick\"");
    let same_numbers = FuzzyEngine::parse(&renamed, "renamed.toml").unwrap();
    assert_eq!(same_numbers.kernel(), Kernel::CompiledPaper);
    for (from, to) in [
        ("value = 7.0", "value = 7.5"),
        (
            "triangle = [0.0, 500.0, 1000.0]",
            "triangle = [0.0, 400.0, 1000.0]",
        ),
        (
            "triangle = [0.0, 0.0, 500.0]",
            "triangle = [0.0, 0.0, 600.0]",
        ),
    ] {
        assert!(PAPER_RULE_BASE.contains(from), "{from}");
        let changed =
            FuzzyEngine::parse(&PAPER_RULE_BASE.replacen(from, to, 1), "changed.toml").unwrap();
        assert_eq!(changed.kernel(), Kernel::FixedSize, "{from} -> {to}");
    }
    // A rule concluding another term.
    let rule = "when = { distance = \"medium\", closing = \"stationary\" }\nthen = \"slow\"";
    assert!(PAPER_RULE_BASE.contains(rule));
    let other_rule = PAPER_RULE_BASE.replace(
        rule,
        "when = { distance = \"medium\", closing = \"stationary\" }\nthen = \"average\"",
    );
    let engine = FuzzyEngine::parse(&other_rule, "rules.toml").unwrap();
    assert_eq!(engine.kernel(), Kernel::FixedSize);
}

#[test]
fn the_default_pipeline_runs_the_compiled_rule_base() {
    let config = ControllerConfig::default();
    let velocity = config
        .velocity(RobotParams::default(), Path::new("."), "dodger.toml")
        .unwrap();
    let pipeline = Pipeline::new(config.tracking.clone(), velocity, &[Point2::new(6.0, 0.5)]);
    assert_eq!(
        pipeline.controller().engine().kernel(),
        Kernel::CompiledPaper
    );
    let product = FuzzyConfig {
        and: Some(AndOperator::Product),
        ..FuzzyConfig::default()
    };
    let engine = product.engine(Path::new("."), "dodger.toml").unwrap();
    assert_eq!(engine.kernel(), Kernel::CompiledPaper);
    assert_eq!(engine.and_operator(), AndOperator::Product);
}
