//! The evaluation half of the fuzzy engine: a validated rule base laid out
//! flat for speed, and the buffers one evaluation writes into.

use serde::{Deserialize, Serialize};

/// A trapezoidal membership function `(a, b, c, d)`: 0 outside `[a, d]`,
/// rising on `[a, b]`, 1 on `[b, c]`, falling on `[c, d]`. A triangle has
/// `b == c`; `a == b` or `c == d` is a shoulder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Term {
    /// Left foot.
    pub a: f64,
    /// Left end of the top.
    pub b: f64,
    /// Right end of the top.
    pub c: f64,
    /// Right foot.
    pub d: f64,
}

impl Term {
    /// Membership of `x` in this term, in [0, 1].
    #[inline(always)]
    pub fn membership(&self, x: f64) -> f64 {
        if x < self.a || x > self.d {
            0.0
        } else if x < self.b {
            // x >= a and x < b, so b > a: no division by zero.
            (x - self.a) / (self.b - self.a)
        } else if x <= self.c {
            1.0
        } else {
            // x > c and x <= d, so d > c.
            (self.d - x) / (self.d - self.c)
        }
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
/// indices of its terms in that list, so evaluating is a few tight loops over
/// contiguous memory with no lookups by name.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyEngine {
    pub(crate) inputs: Vec<InputVariable>,
    pub(crate) terms: Vec<Term>,
    pub(crate) output_names: Vec<String>,
    pub(crate) output_values: Vec<f64>,
    /// `inputs.len()` term indices per rule, rule after rule.
    pub(crate) rule_terms: Vec<u32>,
    /// The output term each rule concludes.
    pub(crate) rule_outputs: Vec<u32>,
    pub(crate) and: AndOperator,
    pub(crate) aggregation: Aggregation,
    /// Index of the output term a NaN input gives.
    pub(crate) fault_output: usize,
}

/// What one evaluation computed: memberships, output strengths and the
/// output. Allocated once by [`FuzzyEngine::evaluation`], reused every call.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    memberships: Vec<f64>,
    strengths: Vec<f64>,
    output: f64,
    fault: bool,
}

impl Evaluation {
    /// Membership of the inputs in every term, all inputs' terms in order.
    pub fn memberships(&self) -> &[f64] {
        &self.memberships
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
            memberships: vec![0.0; self.terms.len()],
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
    /// the fault output (the paper's "stop"). Allocation-free.
    ///
    /// # Panics
    /// When `inputs` or `eval` were not made for this engine (a programming
    /// error, checked with `debug_assert!`; in release the extra inputs are
    /// ignored and missing ones read as NaN).
    pub fn evaluate(&self, inputs: &[f64], eval: &mut Evaluation) -> f64 {
        debug_assert_eq!(inputs.len(), self.inputs.len(), "one value per input");
        debug_assert_eq!(eval.memberships.len(), self.terms.len(), "eval of this engine");
        for (index, variable) in self.inputs.iter().enumerate() {
            let x = inputs.get(index).copied().unwrap_or(f64::NAN);
            if x.is_nan() {
                return self.fault(eval);
            }
            let x = x.clamp(variable.min, variable.max);
            let range = variable.first_term..variable.first_term + variable.term_names.len();
            for (mu, term) in eval.memberships[range.clone()]
                .iter_mut()
                .zip(&self.terms[range])
            {
                *mu = term.membership(x);
            }
        }
        match (self.and, self.aggregation) {
            (AndOperator::Min, Aggregation::Max) => self.fire::<MinAnd, MaxAggregate>(eval),
            (AndOperator::Min, Aggregation::Sum) => self.fire::<MinAnd, SumAggregate>(eval),
            (AndOperator::Product, Aggregation::Max) => {
                self.fire::<ProductAnd, MaxAggregate>(eval)
            }
            (AndOperator::Product, Aggregation::Sum) => {
                self.fire::<ProductAnd, SumAggregate>(eval)
            }
        }
        eval.fault = false;
        eval.output = self.defuzzify(&eval.strengths);
        eval.output
    }

    fn fault(&self, eval: &mut Evaluation) -> f64 {
        eval.memberships.fill(0.0);
        eval.strengths.fill(0.0);
        eval.fault = true;
        eval.output = self.output_values[self.fault_output];
        eval.output
    }

    /// Fires every rule and aggregates into the output strengths. Generic over
    /// the operators and specialised for the common input counts, so the inner
    /// loop has neither a branch on the operator nor a loop over the inputs.
    #[inline(always)]
    fn fire<A: And, G: Aggregate>(&self, eval: &mut Evaluation) {
        eval.strengths.fill(0.0);
        match self.inputs.len() {
            1 => self.fire_n::<A, G, 1>(eval),
            2 => self.fire_n::<A, G, 2>(eval),
            3 => self.fire_n::<A, G, 3>(eval),
            _ => self.fire_any::<A, G>(eval),
        }
    }

    #[inline(always)]
    fn fire_n<A: And, G: Aggregate, const N: usize>(&self, eval: &mut Evaluation) {
        let mu = &eval.memberships;
        let strengths = &mut eval.strengths;
        for (terms, &output) in self
            .rule_terms
            .chunks_exact(N)
            .zip(self.rule_outputs.iter())
        {
            let mut strength = mu[terms[0] as usize];
            for &term in &terms[1..] {
                strength = A::and(strength, mu[term as usize]);
            }
            let slot = &mut strengths[output as usize];
            *slot = G::aggregate(*slot, strength);
        }
    }

    fn fire_any<A: And, G: Aggregate>(&self, eval: &mut Evaluation) {
        let n = self.inputs.len();
        let mu = &eval.memberships;
        let strengths = &mut eval.strengths;
        for (terms, &output) in self
            .rule_terms
            .chunks_exact(n)
            .zip(self.rule_outputs.iter())
        {
            let strength = terms[1..]
                .iter()
                .fold(mu[terms[0] as usize], |s, &t| A::and(s, mu[t as usize]));
            let slot = &mut strengths[output as usize];
            *slot = G::aggregate(*slot, strength);
        }
    }

    /// Weighted average of the output values (paper Eq. 7), summed in term
    /// order from 0.0 so the result is reproducible to the last bit.
    #[inline(always)]
    fn defuzzify(&self, strengths: &[f64]) -> f64 {
        let mut numerator = 0.0;
        let mut denominator = 0.0;
        for (&mu, &value) in strengths.iter().zip(&self.output_values) {
            numerator += mu * value;
            denominator += mu;
        }
        if denominator > 0.0 {
            numerator / denominator
        } else {
            0.0
        }
    }
}
