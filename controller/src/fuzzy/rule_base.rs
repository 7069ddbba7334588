//! The rule-base file format (TOML) and its validation into a [`FuzzyEngine`].
//!
//! The format, as `controller/fuzzy/paper.toml` shows it:
//!
//! ```toml
//! and = "min"            # or "product"
//! aggregation = "max"    # or "sum"
//! fault_output = "stop"  # what a NaN input gives
//! [[inputs]]
//! name = "distance"
//! universe = [0.0, 1000.0]
//! terms = [{ name = "low", triangle = [0.0, 0.0, 500.0] }, ...]  # or trapezoid = [a, b, c, d]
//! [[outputs]]
//! name = "stop"
//! value = 0.0
//! [[rules]]
//! when = { distance = "low", closing = "closing" }
//! then = "stop"
//! ```
//!
//! Validation rejects, naming the key: an unknown input or term in a rule, a
//! rule missing an input, a term outside its universe or with unordered
//! corners, a universe that its terms leave uncovered, a missing or duplicated
//! rule for a combination of terms, and duplicate names.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::engine::{
    Aggregation, AndOperator, FuzzyEngine, InputVariable, Kernel, MAX_INPUTS, MAX_TERMS, Term,
};
use crate::config::{ConfigError, InvalidValue, load_toml, parse_toml};

/// The paper's rule base (ALGORITHM.md section 2), the built-in default.
pub const PAPER_RULE_BASE: &str = include_str!("../../fuzzy/paper.toml");

/// A rule-base file as written, before validation.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleBaseFile {
    /// AND operator.
    pub and: AndOperator,
    /// Aggregation of rules with the same conclusion.
    pub aggregation: Aggregation,
    /// Name of the output term a NaN input gives.
    pub fault_output: String,
    /// Input variables, in the order `evaluate` takes their values.
    pub inputs: Vec<InputFile>,
    /// Output singletons.
    pub outputs: Vec<OutputFile>,
    /// The rules.
    pub rules: Vec<RuleFile>,
}

/// One input variable as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    /// Name, used by the rules.
    pub name: String,
    /// Unit, for documentation and plots.
    #[serde(default)]
    pub unit: String,
    /// `[min, max]`; inputs are clamped to it.
    pub universe: [f64; 2],
    /// The input's terms.
    pub terms: Vec<TermFile>,
}

/// One term as written: a triangle or a trapezoid.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermFile {
    /// Name, used by the rules.
    pub name: String,
    /// `[a, b, c]`: feet a and c, peak b.
    pub triangle: Option<[f64; 3]>,
    /// `[a, b, c, d]`: feet a and d, top from b to c.
    pub trapezoid: Option<[f64; 4]>,
}

/// One output singleton as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputFile {
    /// Name, used by the rules.
    pub name: String,
    /// The crisp value.
    pub value: f64,
}

/// One rule as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleFile {
    /// The term of every input, by input name.
    pub when: BTreeMap<String, String>,
    /// The output term it concludes.
    pub then: String,
}

/// Most combinations of input terms a rule base may have (so the
/// completeness check stays cheap).
const MAX_COMBINATIONS: usize = 65_536;

impl FuzzyEngine {
    /// The paper's rule base (ALGORITHM.md section 2).
    pub fn paper() -> Self {
        Self::parse(PAPER_RULE_BASE, "<built-in paper.toml>")
            .expect("the built-in rule base is valid; a test checks it")
    }

    /// Reads, parses and validates a rule-base file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file: RuleBaseFile = load_toml(path)?;
        let label = path.display().to_string();
        file.validate().map_err(|e| ConfigError::invalid(label, e))
    }

    /// Parses and validates rule-base text; `label` names it in errors.
    pub fn parse(text: &str, label: &str) -> Result<Self, ConfigError> {
        let file: RuleBaseFile = parse_toml(text, label)?;
        file.validate().map_err(|e| ConfigError::invalid(label, e))
    }
}

impl RuleBaseFile {
    /// Checks the rule base and lays it out for evaluation.
    pub fn validate(&self) -> Result<FuzzyEngine, InvalidValue> {
        if self.inputs.is_empty() || self.inputs.len() > MAX_INPUTS {
            return Err(InvalidValue::new(
                "",
                "inputs",
                format!("{} inputs", self.inputs.len()),
                format!("1 to {MAX_INPUTS} inputs"),
            ));
        }
        let mut inputs = Vec::with_capacity(self.inputs.len());
        let mut terms = Vec::new();
        for (index, input) in self.inputs.iter().enumerate() {
            let prefix = format!("inputs[{index}].");
            if self.inputs[..index].iter().any(|i| i.name == input.name) {
                return Err(InvalidValue::new(
                    &prefix,
                    "name",
                    format!("{:?}", input.name),
                    "a name no other input has",
                ));
            }
            let first_term = terms.len();
            terms.extend(validate_input(input, &prefix)?);
            if terms.len() > MAX_TERMS {
                return Err(InvalidValue::new(
                    &prefix,
                    "terms",
                    format!("{} terms in all", terms.len()),
                    format!("at most {MAX_TERMS} terms over all inputs"),
                ));
            }
            inputs.push(InputVariable {
                name: input.name.clone(),
                min: input.universe[0],
                max: input.universe[1],
                first_term,
                term_names: input.terms.iter().map(|t| t.name.clone()).collect(),
            });
        }

        if self.outputs.is_empty() {
            return Err(InvalidValue::new(
                "",
                "outputs",
                "[]",
                "at least one output term",
            ));
        }
        for (index, output) in self.outputs.iter().enumerate() {
            let prefix = format!("outputs[{index}].");
            if self.outputs[..index].iter().any(|o| o.name == output.name) {
                return Err(InvalidValue::new(
                    &prefix,
                    "name",
                    format!("{:?}", output.name),
                    "a name no other output has",
                ));
            }
            if !output.value.is_finite() {
                return Err(InvalidValue::new(
                    &prefix,
                    "value",
                    output.value,
                    "a finite number",
                ));
            }
        }
        let output_names: Vec<String> = self.outputs.iter().map(|o| o.name.clone()).collect();
        let output_index = |name: &str, prefix: &str, key: &str| {
            output_names.iter().position(|n| n == name).ok_or_else(|| {
                InvalidValue::new(
                    prefix,
                    key,
                    format!("{name:?}"),
                    format!("one of {}", output_names.join(", ")),
                )
            })
        };
        let fault_output = output_index(&self.fault_output, "", "fault_output")?;

        let rule_table = self.validate_rules(&inputs, &output_index)?;
        let term_inputs = inputs
            .iter()
            .enumerate()
            .flat_map(|(i, input)| std::iter::repeat_n(i as u8, input.term_names.len()))
            .collect();
        let (rule_terms, output_rule_ends) =
            group_by_output(&rule_table, &inputs, self.outputs.len());
        let mut engine = FuzzyEngine {
            inputs,
            terms,
            output_values: self.outputs.iter().map(|o| o.value).collect(),
            output_names,
            term_inputs,
            rule_terms,
            output_rule_ends,
            and: self.and,
            aggregation: self.aggregation,
            fault_output,
            kernel: Kernel::General,
            fixed: None,
        };
        engine.build_fixed();
        engine.kernel = engine.select_kernel();
        Ok(engine)
    }

    /// Resolves every rule to its place in the dense rule table and checks
    /// that each combination of input terms has exactly one rule.
    fn validate_rules(
        &self,
        inputs: &[InputVariable],
        output_index: &dyn Fn(&str, &str, &str) -> Result<usize, InvalidValue>,
    ) -> Result<Vec<u32>, InvalidValue> {
        let combinations = inputs
            .iter()
            .try_fold(1usize, |n, i| n.checked_mul(i.term_names.len()))
            .filter(|&n| n <= MAX_COMBINATIONS)
            .ok_or_else(|| {
                InvalidValue::new(
                    "",
                    "inputs",
                    "too many terms",
                    format!("at most {MAX_COMBINATIONS} combinations of input terms"),
                )
            })?;
        const UNSET: u32 = u32::MAX;
        let mut table = vec![UNSET; combinations];
        // Which rule filled each slot, for the duplicate message.
        let mut filled_by = vec![0usize; combinations];
        for (index, rule) in self.rules.iter().enumerate() {
            let prefix = format!("rules[{index}].");
            let when_prefix = format!("{prefix}when.");
            if let Some(unknown) = rule
                .when
                .keys()
                .find(|k| !inputs.iter().any(|i| &i.name == *k))
            {
                let names: Vec<&str> = inputs.iter().map(|i| i.name.as_str()).collect();
                return Err(InvalidValue::new(
                    &when_prefix,
                    unknown,
                    format!("{:?}", rule.when[unknown]),
                    format!("only inputs {}", names.join(", ")),
                ));
            }
            let mut slot = 0;
            for input in inputs {
                let allowed = || format!("one of {}", input.term_names.join(", "));
                let term = rule.when.get(&input.name).ok_or_else(|| {
                    InvalidValue::new(&when_prefix, &input.name, "missing", allowed())
                })?;
                let local = input
                    .term_names
                    .iter()
                    .position(|t| t == term)
                    .ok_or_else(|| {
                        InvalidValue::new(&when_prefix, &input.name, format!("{term:?}"), allowed())
                    })?;
                slot = slot * input.term_names.len() + local;
            }
            let output = output_index(&rule.then, &prefix, "then")?;
            if table[slot] != UNSET {
                return Err(InvalidValue::new(
                    &prefix,
                    "when",
                    describe_when(rule),
                    format!(
                        "a combination no other rule has (rules[{}] has it)",
                        filled_by[slot]
                    ),
                ));
            }
            table[slot] = output as u32;
            filled_by[slot] = index;
        }
        if let Some(missing) = table.iter().position(|&o| o == UNSET) {
            return Err(InvalidValue::new(
                "",
                "rules",
                format!("no rule for {}", describe_combination(inputs, missing)),
                "one rule for every combination of input terms",
            ));
        }
        Ok(table)
    }
}

/// Lays the dense rule table out as term indices per rule, grouped by the
/// output term concluded, and returns where each group ends.
fn group_by_output(table: &[u32], inputs: &[InputVariable], outputs: usize) -> (Vec<u8>, Vec<u32>) {
    let mut terms = Vec::with_capacity(table.len() * inputs.len());
    let mut ends = Vec::with_capacity(outputs);
    let mut rules = 0;
    for output in 0..outputs as u32 {
        for (slot, _) in table.iter().enumerate().filter(|&(_, &o)| o == output) {
            let start = terms.len();
            let mut rest = slot;
            for input in inputs.iter().rev() {
                let n = input.term_names.len();
                // Validation caps the terms at MAX_TERMS (256), so they fit a u8.
                terms.push((input.first_term + rest % n) as u8);
                rest /= n;
            }
            terms[start..].reverse();
            rules += 1;
        }
        ends.push(rules);
    }
    (terms, ends)
}

fn describe_when(rule: &RuleFile) -> String {
    rule.when
        .iter()
        .map(|(k, v)| format!("{k} = {v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The terms of the combination at `slot` of the dense rule table.
fn describe_combination(inputs: &[InputVariable], mut slot: usize) -> String {
    let mut parts = Vec::with_capacity(inputs.len());
    for input in inputs.iter().rev() {
        let n = input.term_names.len();
        parts.push(format!("{} = {:?}", input.name, input.term_names[slot % n]));
        slot /= n;
    }
    parts.reverse();
    parts.join(", ")
}

fn validate_input(input: &InputFile, prefix: &str) -> Result<Vec<Term>, InvalidValue> {
    let [min, max] = input.universe;
    if !(min.is_finite() && max.is_finite() && min < max) {
        return Err(InvalidValue::new(
            prefix,
            "universe",
            format!("[{min}, {max}]"),
            "[min, max] with finite min < max",
        ));
    }
    if input.terms.is_empty() {
        return Err(InvalidValue::new(
            prefix,
            "terms",
            "[]",
            "at least one term",
        ));
    }
    let mut terms = Vec::with_capacity(input.terms.len());
    for (index, term) in input.terms.iter().enumerate() {
        let term_prefix = format!("{prefix}terms[{index}].");
        if input.terms[..index].iter().any(|t| t.name == term.name) {
            return Err(InvalidValue::new(
                &term_prefix,
                "name",
                format!("{:?}", term.name),
                "a name no other term of this input has",
            ));
        }
        let (key, corners) = match (term.triangle, term.trapezoid) {
            (Some([a, b, c]), None) => ("triangle", [a, b, b, c]),
            (None, Some(corners)) => ("trapezoid", corners),
            _ => {
                return Err(InvalidValue::new(
                    &term_prefix,
                    "triangle",
                    "none or both of triangle and trapezoid",
                    "exactly one of triangle = [a, b, c] or trapezoid = [a, b, c, d]",
                ));
            }
        };
        let [a, b, c, d] = corners;
        let shown = match key {
            "triangle" => format!("[{a}, {b}, {d}]"),
            _ => format!("[{a}, {b}, {c}, {d}]"),
        };
        if !(corners.iter().all(|v| v.is_finite()) && a <= b && b <= c && c <= d && a < d) {
            return Err(InvalidValue::new(
                &term_prefix,
                key,
                shown,
                "finite corners in order, a <= b <= c <= d, with a < d",
            ));
        }
        if a < min || d > max {
            return Err(InvalidValue::new(
                &term_prefix,
                key,
                shown,
                format!("corners inside the universe [{min}, {max}]"),
            ));
        }
        terms.push(Term::new(a, b, c, d));
    }
    if let Some(gap) = first_uncovered_point(&terms, min, max) {
        return Err(InvalidValue::new(
            prefix,
            "terms",
            format!("no term above 0 at {gap}"),
            format!("terms whose union covers the universe [{min}, {max}]"),
        ));
    }
    Ok(terms)
}

/// A point of `[min, max]` where every term's membership is 0, if any.
///
/// A term is positive on the open interval `(a, d)` and on its top `[b, c]`,
/// so the universe is covered when, walking from `min` to `max`, each point
/// reached lies inside some term's positive set.
fn first_uncovered_point(terms: &[Term], min: f64, max: f64) -> Option<f64> {
    let corners: Vec<[f64; 4]> = terms.iter().map(Term::corners).collect();
    // The walk: `reach` is covered up to, and `closed` says whether `reach`
    // itself is covered.
    let mut reach = min;
    let mut closed = false;
    loop {
        // Extend the covered stretch as far as any term carries it.
        let mut advanced = false;
        for &[a, b, c, d] in &corners {
            // Positive set: (a, d) union [b, c].
            let starts_ok = a < reach || (a == reach && closed) || (b <= reach && reach <= c);
            if !starts_ok {
                continue;
            }
            if d > reach {
                reach = d;
                closed = c == d;
                advanced = true;
            } else if d == reach && c == d && !closed {
                closed = true;
                advanced = true;
            }
        }
        if reach >= max && closed || reach > max {
            return None;
        }
        if !advanced {
            return Some(reach);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(a: f64, b: f64, c: f64) -> Term {
        Term::new(a, b, b, c)
    }

    #[test]
    fn the_paper_partitions_cover_their_universes() {
        let distance = [
            tri(0.0, 0.0, 500.0),
            tri(0.0, 500.0, 1000.0),
            tri(500.0, 1000.0, 1000.0),
        ];
        assert_eq!(first_uncovered_point(&distance, 0.0, 1000.0), None);
    }

    #[test]
    fn a_hole_between_terms_is_found() {
        let terms = [tri(0.0, 0.0, 400.0), tri(500.0, 1000.0, 1000.0)];
        assert_eq!(first_uncovered_point(&terms, 0.0, 1000.0), Some(400.0));
    }

    #[test]
    fn a_missing_left_shoulder_leaves_the_universe_minimum_uncovered() {
        let terms = [tri(0.0, 500.0, 1000.0), tri(500.0, 1000.0, 1000.0)];
        assert_eq!(first_uncovered_point(&terms, 0.0, 1000.0), Some(0.0));
    }

    #[test]
    fn a_missing_right_shoulder_leaves_the_universe_maximum_uncovered() {
        let terms = [tri(0.0, 0.0, 500.0), tri(0.0, 500.0, 1000.0)];
        assert_eq!(first_uncovered_point(&terms, 0.0, 1000.0), Some(1000.0));
    }

    #[test]
    fn triangles_touching_at_their_feet_leave_that_point_uncovered() {
        let terms = [tri(0.0, 0.0, 500.0), tri(500.0, 1000.0, 1000.0)];
        assert_eq!(first_uncovered_point(&terms, 0.0, 1000.0), Some(500.0));
    }
}
