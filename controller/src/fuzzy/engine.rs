//! The evaluation half of the fuzzy engine: a validated rule base laid out
//! flat for speed, and the buffers one evaluation writes into.

use serde::{Deserialize, Serialize};

/// Most inputs a rule base may have (the rule table grows as the product of
/// the term counts long before this matters). A power of two, see
/// [`FuzzyEngine::evaluate`].
pub const MAX_INPUTS: usize = 16;

/// Most terms a rule base may have, over all its inputs.
pub const MAX_TERMS: usize = 256;

/// A trapezoidal membership function `(a, b, c, d)`: 0 outside `[a, d]`,
/// rising on `[a, b]`, 1 on `[b, c]`, falling on `[c, d]`. A triangle has
/// `b == c`; `a == b` or `c == d` is a vertical edge (a shoulder).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Term {
    corners: [f64; 4],
    /// Rising edge as `(x - a) * rise_slope + rise_offset`.
    rise_slope: f64,
    rise_offset: f64,
    /// Falling edge as `(d - x) * fall_slope + fall_offset`.
    fall_slope: f64,
    fall_offset: f64,
}

impl Term {
    /// A term from its corners; they must be finite with `a <= b <= c <= d`
    /// and `a < d` (the rule-base validation checks this).
    pub fn new(a: f64, b: f64, c: f64, d: f64) -> Self {
        // A sloped edge is a multiplication by the precomputed reciprocal (at
        // most one rounding away from dividing). A vertical edge is a step:
        // (x - a) * MAX + 1 is >= 1 from x = a on and <= 0 below it (for any
        // x more than 1e-308 below), so no infinity or NaN ever arises.
        let edge = |width: f64| {
            if width > 0.0 {
                (1.0 / width, 0.0)
            } else {
                (f64::MAX, 1.0)
            }
        };
        let (rise_slope, rise_offset) = edge(b - a);
        let (fall_slope, fall_offset) = edge(d - c);
        Self {
            corners: [a, b, c, d],
            rise_slope,
            rise_offset,
            fall_slope,
            fall_offset,
        }
    }

    /// The corners `[a, b, c, d]`.
    pub fn corners(&self) -> [f64; 4] {
        self.corners
    }

    /// Membership of `x` in this term, in [0, 1].
    ///
    /// Both edges are evaluated and the smaller kept, with multiplications
    /// and min/max only: no division and no data-dependent branch, so a
    /// stream of varied inputs never stalls on a mispredicted jump.
    #[inline(always)]
    pub fn membership(&self, x: f64) -> f64 {
        let [a, _, _, d] = self.corners;
        let rise = (x - a) * self.rise_slope + self.rise_offset;
        let fall = (d - x) * self.fall_slope + self.fall_offset;
        let top = if rise < fall { rise } else { fall };
        let capped = if top < 1.0 { top } else { 1.0 };
        if capped > 0.0 { capped } else { 0.0 }
    }
}

/// How the antecedents of a rule combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AndOperator {
    /// The smallest membership (the paper's).
    Min,
    /// The product of the memberships.
    Product,
}

/// How the rules concluding one output term combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregation {
    /// The strongest rule (the paper's).
    Max,
    /// The sum of the rule strengths.
    Sum,
}

/// One input variable: its universe and where its terms sit in the flat list.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct InputVariable {
    pub(crate) name: String,
    pub(crate) min: f64,
    pub(crate) max: f64,
    /// Index of the input's first term in [`FuzzyEngine::terms`].
    pub(crate) first_term: usize,
    pub(crate) term_names: Vec<String>,
}

/// A validated zero-order Sugeno rule base, ready to evaluate.
///
/// Terms of all inputs are stored in one flat list and each rule as the
/// indices of its terms in that list, with the rules grouped by conclusion:
/// evaluating is a few loops of fixed length over contiguous memory (so the
/// branch predictor learns them), no lookups by name, and each output's
/// strength is accumulated in a register rather than scattered through
/// memory.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyEngine {
    pub(crate) inputs: Vec<InputVariable>,
    pub(crate) terms: Vec<Term>,
    /// The input each term belongs to.
    pub(crate) term_inputs: Vec<u8>,
    pub(crate) output_names: Vec<String>,
    pub(crate) output_values: Vec<f64>,
    /// Every rule as `inputs.len()` global term indices, the rules grouped by
    /// the output term they conclude (in output order, and in the order of
    /// the rule table within a group). Indices are `u8` because the
    /// memberships live in an array of [`MAX_TERMS`], so no index can be out
    /// of bounds and the rule loop carries no bounds checks.
    pub(crate) rule_terms: Vec<u8>,
    /// For each output term, the end of its group of rules (a rule count).
    pub(crate) output_rule_ends: Vec<u32>,
    pub(crate) and: AndOperator,
    pub(crate) aggregation: Aggregation,
    /// Index of the output term a NaN input gives.
    pub(crate) fault_output: usize,
}

/// What one evaluation computed: memberships, output strengths and the
/// output. Allocated once by [`FuzzyEngine::evaluation`], reused every call.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Memberships of every term; only the first `term_count` are used.
    memberships: Box<[f64; MAX_TERMS]>,
    term_count: usize,
    strengths: Vec<f64>,
    output: f64,
    fault: bool,
}

impl Evaluation {
    /// Membership of the inputs in every term, all inputs' terms in order.
    pub fn memberships(&self) -> &[f64] {
        &self.memberships[..self.term_count]
    }

    /// Strength of each output term after aggregation, in configuration order.
    pub fn strengths(&self) -> &[f64] {
        &self.strengths
    }

    /// The defuzzified output of the last evaluation.
    pub fn output(&self) -> f64 {
        self.output
    }

    /// Whether the last evaluation saw a NaN input (and so gave the fault output).
    pub fn fault(&self) -> bool {
        self.fault
    }
}

trait And {
    fn and(a: f64, b: f64) -> f64;
}
trait Aggregate {
    fn aggregate(acc: f64, strength: f64) -> f64;
}
struct MinAnd;
struct ProductAnd;
struct MaxAggregate;
struct SumAggregate;

impl And for MinAnd {
    #[inline(always)]
    fn and(a: f64, b: f64) -> f64 {
        a.min(b)
    }
}
impl And for ProductAnd {
    #[inline(always)]
    fn and(a: f64, b: f64) -> f64 {
        a * b
    }
}
impl Aggregate for MaxAggregate {
    #[inline(always)]
    fn aggregate(acc: f64, strength: f64) -> f64 {
        acc.max(strength)
    }
}
impl Aggregate for SumAggregate {
    #[inline(always)]
    fn aggregate(acc: f64, strength: f64) -> f64 {
        acc + strength
    }
}

impl FuzzyEngine {
    /// Buffers sized for this engine, to pass to [`FuzzyEngine::evaluate`].
    pub fn evaluation(&self) -> Evaluation {
        Evaluation {
            memberships: Box::new([0.0; MAX_TERMS]),
            term_count: self.terms.len(),
            strengths: vec![0.0; self.output_values.len()],
            output: 0.0,
            fault: false,
        }
    }

    /// Number of input variables.
    pub fn input_count(&self) -> usize {
        self.inputs.len()
    }

    /// Index of the input called `name`.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|i| i.name == name)
    }

    /// Name of input `input`.
    pub fn input_name(&self, input: usize) -> &str {
        &self.inputs[input].name
    }

    /// Universe `(min, max)` of input `input`; inputs are clamped to it.
    pub fn universe(&self, input: usize) -> (f64, f64) {
        (self.inputs[input].min, self.inputs[input].max)
    }

    /// Term names of input `input`.
    pub fn term_names(&self, input: usize) -> &[String] {
        &self.inputs[input].term_names
    }

    /// The range of `input`'s terms within [`Evaluation::memberships`].
    pub fn term_range(&self, input: usize) -> std::ops::Range<usize> {
        let first = self.inputs[input].first_term;
        first..first + self.inputs[input].term_names.len()
    }

    /// Membership function of term `term` of input `input`.
    pub fn term(&self, input: usize, term: usize) -> Term {
        self.terms[self.inputs[input].first_term + term]
    }

    /// Output term names, in configuration order.
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// Output term values, in configuration order.
    pub fn output_values(&self) -> &[f64] {
        &self.output_values
    }

    /// The AND operator in use.
    pub fn and_operator(&self) -> AndOperator {
        self.and
    }

    /// The aggregation in use.
    pub fn aggregation(&self) -> Aggregation {
        self.aggregation
    }

    /// The same rule base with other operators (for comparing variants).
    pub fn with_operators(mut self, and: AndOperator, aggregation: Aggregation) -> Self {
        self.and = and;
        self.aggregation = aggregation;
        self
    }

    /// Evaluates the rule base for `inputs` (one value per input variable, in
    /// configuration order), writes memberships and strengths into `eval` and
    /// returns the defuzzified output.
    ///
    /// Inputs are clamped to their universes; a NaN input is a fault and gives
    /// the fault output (the paper's "stop"), and so do missing inputs.
    /// Allocation-free. `eval` must come from this engine's
    /// [`FuzzyEngine::evaluation`] (checked with `debug_assert!`).
    pub fn evaluate(&self, inputs: &[f64], eval: &mut Evaluation) -> f64 {
        debug_assert_eq!(inputs.len(), self.inputs.len(), "one value per input");
        debug_assert_eq!(eval.term_count, self.terms.len(), "eval of this engine");
        if inputs.len() < self.inputs.len() {
            return self.fault(eval);
        }
        // Clamp every input first, then run one flat loop over all terms:
        // fewer, longer loops than a loop of loops, which matters at ~20 ns.
        let mut clamped = [0.0; MAX_INPUTS];
        for ((slot, variable), &x) in clamped.iter_mut().zip(&self.inputs).zip(inputs) {
            if x.is_nan() {
                return self.fault(eval);
            }
            *slot = x.clamp(variable.min, variable.max);
        }
        for ((mu, term), &input) in eval
            .memberships
            .iter_mut()
            .zip(&self.terms)
            .zip(&self.term_inputs)
        {
            // MAX_INPUTS is a power of two and validation keeps inputs below
            // it, so the mask changes nothing and spares the bounds check.
            *mu = term.membership(clamped[usize::from(input) & (MAX_INPUTS - 1)]);
        }
        eval.fault = false;
        eval.output = match (self.and, self.aggregation) {
            (AndOperator::Min, Aggregation::Max) => self.fire::<MinAnd, MaxAggregate>(eval),
            (AndOperator::Min, Aggregation::Sum) => self.fire::<MinAnd, SumAggregate>(eval),
            (AndOperator::Product, Aggregation::Max) => self.fire::<ProductAnd, MaxAggregate>(eval),
            (AndOperator::Product, Aggregation::Sum) => self.fire::<ProductAnd, SumAggregate>(eval),
        };
        eval.output
    }

    fn fault(&self, eval: &mut Evaluation) -> f64 {
        eval.memberships.fill(0.0);
        eval.strengths.fill(0.0);
        eval.fault = true;
        eval.output = self.output_values[self.fault_output];
        eval.output
    }

    /// Fires every rule, aggregates per output term and defuzzifies. Generic
    /// over the operators and specialised for the common input counts, so the
    /// inner loop has neither a branch on the operator nor a loop over inputs.
    #[inline(always)]
    fn fire<A: And, G: Aggregate>(&self, eval: &mut Evaluation) -> f64 {
        match self.inputs.len() {
            1 => self.fire_n::<A, G, 1>(eval),
            2 => self.fire_n::<A, G, 2>(eval),
            3 => self.fire_n::<A, G, 3>(eval),
            n => self.fire_any::<A, G>(eval, n),
        }
    }

    #[inline(always)]
    fn fire_n<A: And, G: Aggregate, const N: usize>(&self, eval: &mut Evaluation) -> f64 {
        let (rules, _) = self.rule_terms.as_chunks::<N>();
        self.fire_groups(eval, |mu, group_start, group_end| {
            let mut strength = 0.0;
            for terms in &rules[group_start..group_end] {
                let mut fired = mu[usize::from(terms[0])];
                for &term in &terms[1..] {
                    fired = A::and(fired, mu[usize::from(term)]);
                }
                strength = G::aggregate(strength, fired);
            }
            strength
        })
    }

    fn fire_any<A: And, G: Aggregate>(&self, eval: &mut Evaluation, n: usize) -> f64 {
        self.fire_groups(eval, |mu, group_start, group_end| {
            self.rule_terms[group_start * n..group_end * n]
                .chunks_exact(n)
                .map(|terms| {
                    terms[1..].iter().fold(mu[usize::from(terms[0])], |s, &t| {
                        A::and(s, mu[usize::from(t)])
                    })
                })
                .fold(0.0, G::aggregate)
        })
    }

    /// Runs `group_strength(memberships, first rule, end rule)` for each
    /// output term's group of rules, stores the strengths and returns their
    /// weighted average (paper Eq. 7), summed in term order from 0.0 so the
    /// result is reproducible to the last bit.
    #[inline(always)]
    fn fire_groups<F: Fn(&[f64; MAX_TERMS], usize, usize) -> f64>(
        &self,
        eval: &mut Evaluation,
        group_strength: F,
    ) -> f64 {
        let mu: &[f64; MAX_TERMS] = &eval.memberships;
        let mut numerator = 0.0;
        let mut denominator = 0.0;
        let mut start = 0;
        for ((slot, &end), &value) in eval
            .strengths
            .iter_mut()
            .zip(&self.output_rule_ends)
            .zip(&self.output_values)
        {
            let end = end as usize;
            let strength = group_strength(mu, start, end);
            start = end;
            *slot = strength;
            numerator += strength * value;
            denominator += strength;
        }
        if denominator > 0.0 {
            numerator / denominator
        } else {
            0.0
        }
    }
}
