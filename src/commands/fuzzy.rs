//! `dodger fuzzy eval` and `dodger fuzzy surface`.

use std::io::{BufRead, BufWriter, Write};

use anyhow::{Context, Result};
use controller::fuzzy::{Aggregation, AndOperator, FuzzyEngine};

use super::InputError;
use crate::cli::{FuzzyCommand, FuzzyVariant, RuleBaseArgs};
use crate::plot::{self, surface::Surface};

/// The CSV header `eval` reads.
const INPUT_HEADER: &str = "distance_mm,closing_mm";
/// The CSV header `eval` writes.
const OUTPUT_HEADER: &str = "distance_mm,closing_mm,output,speed_mps";

/// Runs a `dodger fuzzy` subcommand.
pub fn run(command: FuzzyCommand) -> Result<()> {
    match command {
        FuzzyCommand::Eval(args) => {
            let engine = engine(&args.rules)?;
            let stdin = std::io::stdin().lock();
            let stdout = BufWriter::new(std::io::stdout().lock());
            eval(&engine, args.rules.speed_scale, stdin, stdout)
        }
        FuzzyCommand::Surface(args) => {
            let engine = engine(&args.rules)?;
            if engine.input_count() != 2 {
                return Err(InputError(format!(
                    "a surface needs a rule base with two inputs; this one has {}",
                    engine.input_count()
                ))
                .into());
            }
            let variant = match (engine.and_operator(), engine.aggregation()) {
                (AndOperator::Min, Aggregation::Max) => "min-max",
                (AndOperator::Product, Aggregation::Sum) => "product-sum",
                (AndOperator::Min, Aggregation::Sum) => "min-sum",
                (AndOperator::Product, Aggregation::Max) => "product-max",
            };
            let surface = Surface::sample(&engine, &format!("Fuzzy control surface ({variant})"))
                .with_labels(
                    "distance to the major obstacle (mm)",
                    "closing speed (mm/s)",
                );
            plot::render(&args.out, (900, 700), &surface)
        }
    }
}

/// The rule base the arguments ask for.
fn engine(args: &RuleBaseArgs) -> Result<FuzzyEngine> {
    let engine = match &args.config {
        Some(path) => FuzzyEngine::load(path)?,
        None => FuzzyEngine::paper(),
    };
    Ok(match args.variant {
        None => engine,
        Some(FuzzyVariant::MinMax) => engine.with_operators(AndOperator::Min, Aggregation::Max),
        Some(FuzzyVariant::ProductSum) => {
            engine.with_operators(AndOperator::Product, Aggregation::Sum)
        }
    })
}

/// Reads `distance_mm,closing_mm` rows and writes each with its output (the
/// defuzzified value in the paper's units) and speed command, in full f64
/// precision (the shortest text that parses back to the same number).
///
/// The format is two numeric columns and nothing else, so it is parsed by
/// hand rather than with a CSV crate: no quoting can occur.
fn eval(
    engine: &FuzzyEngine,
    speed_scale: f64,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<()> {
    let mut evaluation = engine.evaluation();
    let mut lines = input.lines().enumerate();
    let header = lines
        .next()
        .map(|(_, l)| l)
        .transpose()
        .context("cannot read stdin")?;
    if header.as_deref().map(str::trim) != Some(INPUT_HEADER) {
        return Err(InputError(format!(
            "stdin line 1: expected the header `{INPUT_HEADER}`, found {:?}",
            header.unwrap_or_default()
        ))
        .into());
    }
    writeln!(output, "{OUTPUT_HEADER}")?;
    for (index, line) in lines {
        let line = line.context("cannot read stdin")?;
        if line.trim().is_empty() {
            continue;
        }
        let (distance_mm, closing_mm) = parse_row(&line).ok_or_else(|| {
            InputError(format!(
                "stdin line {}: expected two numbers, found {line:?}",
                index + 1
            ))
        })?;
        let value = engine.evaluate(&[distance_mm, closing_mm], &mut evaluation);
        writeln!(
            output,
            "{distance_mm},{closing_mm},{value},{}",
            value * speed_scale
        )?;
    }
    output.flush()?;
    Ok(())
}

fn parse_row(line: &str) -> Option<(f64, f64)> {
    let mut fields = line.split(',').map(|f| f.trim().parse::<f64>());
    match (fields.next(), fields.next(), fields.next()) {
        (Some(Ok(d)), Some(Ok(c)), None) => Some((d, c)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_eval(input: &str) -> Result<String> {
        let mut out = Vec::new();
        eval(&FuzzyEngine::paper(), 0.1, input.as_bytes(), &mut out)?;
        Ok(String::from_utf8(out).expect("utf-8"))
    }

    #[test]
    fn eval_writes_the_output_and_the_speed_of_each_row() {
        let out = run_eval("distance_mm,closing_mm\n250,250\n600,100\nNaN,0\n").unwrap();
        assert_eq!(
            out,
            "distance_mm,closing_mm,output,speed_mps\n250,250,2,0.2\n600,100,4.285714285714286,0.4285714285714286\nNaN,0,0,0\n"
        );
    }

    #[test]
    fn eval_rejects_a_missing_header_and_names_the_line_of_a_bad_row() {
        let err = run_eval("1,2\n").unwrap_err();
        assert!(err.to_string().contains("line 1"), "{err}");
        let err = run_eval("distance_mm,closing_mm\n1,2\nx,3\n").unwrap_err();
        assert!(err.to_string().contains("stdin line 3"), "{err}");
        assert!(err.is::<InputError>());
    }
}
