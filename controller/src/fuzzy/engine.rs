//! The evaluation half of the fuzzy engine: a validated rule base laid out
//! flat for speed, and the buffers one evaluation writes into.

use serde::{Deserialize, Serialize};

use super::fixed::{FixedKernel, MAX_FIXED_OUTPUTS, RuleBaseParts};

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
        membership(x, a, d, self.edges())
    }

    /// `[rise_slope, rise_offset, fall_slope, fall_offset]`, as
    /// [`membership`] takes them.
    pub(crate) fn edges(&self) -> [f64; 4] {
        [
            self.rise_slope,
            self.rise_offset,
            self.fall_slope,
            self.fall_offset,
        ]
    }
}

/// Membership of `x` in the term with feet `a` and `d` and the edges of
/// [`Term::edges`]: the one formula the general engine and the compiled
/// rule bases share, so both give the same bits.
#[inline(always)]
pub(crate) fn membership(x: f64, a: f64, d: f64, edges: [f64; 4]) -> f64 {
    let [rise_slope, rise_offset, fall_slope, fall_offset] = edges;
    let rise = (x - a) * rise_slope + rise_offset;
    let fall = (d - x) * fall_slope + fall_offset;
    unit(lesser(rise, fall))
}

/// The smaller of `a` and `b`, for values that are never NaN: one compare
/// and select, where `f64::min` also has to handle NaN.
#[inline(always)]
pub(crate) fn lesser(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The larger of `a` and `b`, for values that are never NaN.
#[inline(always)]
pub(crate) fn greater(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// `v` capped to [0, 1], anything at or below 0 (-0.0 too) giving +0.0.
#[inline(always)]
pub(crate) fn unit(v: f64) -> f64 {
    let capped = if v < 1.0 { v } else { 1.0 };
    if capped > 0.0 { capped } else { 0.0 }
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

/// Which code evaluates a rule base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The tables of the rule base in vectors, walked by loops whose trip
    /// counts come from the rule base: any rule base, and the one for those
    /// too large for [`Kernel::FixedSize`].
    General,
    /// The tables of the rule base in fixed-size arrays of a size class,
    /// padded with terms that never fire: loops of constant length,
    /// unrolled. The classes: 1 input of up to 8 terms, or 2 inputs of up to
    /// 3 terms each, with up to 8 output terms; 2 inputs of up to 5 or 7
    /// terms, or 3 inputs of up to 3 or 5, with up to 16. What a small rule
    /// base loaded at run time runs; the same bits as [`Kernel::General`].
    FixedSize,
    /// The built-in paper rule base compiled to straight-line code
    /// (`compiled_paper.rs`, generated by [`super::codegen`]): chosen when a
    /// rule base has exactly the paper's numbers, whatever its file.
    CompiledPaper,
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
    /// The code that evaluates it.
    pub(crate) kernel: Kernel,
    /// The rule base in the fixed-size tables of its size class, if it fits
    /// one.
    pub(crate) fixed: Option<FixedKernel>,
}

/// What one evaluation computed: memberships, output strengths and the
/// output. Allocated once by [`FuzzyEngine::evaluation`], reused every call.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Memberships of every term; only the first `term_count` are used.
    memberships: Box<[f64; MAX_TERMS]>,
    term_count: usize,
    /// Strengths of every output term; only the first `output_count` are
    /// used, and there are at least [`MAX_FIXED_OUTPUTS`] so the fixed-size
    /// tables write them as one array.
    strengths: Vec<f64>,
    output_count: usize,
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
        &self.strengths[..self.output_count]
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

/// The first `N` inputs, or `None` if one is NaN or missing.
///
/// One load and one check at a time: the caller has typically just stored
/// the inputs one by one, and a single wide load of them would have to wait
/// for both stores to retire (a failed store-to-load forwarding, which
/// doubled the compiled rule base's time), while a load after each check
/// cannot be merged.
#[inline(always)]
pub(crate) fn checked_inputs<const N: usize>(inputs: &[f64]) -> Option<[f64; N]> {
    if inputs.len() < N {
        return None;
    }
    let mut x = [0.0; N];
    for (slot, &value) in x.iter_mut().zip(inputs) {
        if value.is_nan() {
            return None;
        }
        *slot = value;
    }
    Some(x)
}

/// An AND operator, chosen at compile time.
pub(crate) trait And {
    fn and(a: f64, b: f64) -> f64;
}
/// An aggregation, chosen at compile time.
pub(crate) trait Aggregate {
    fn aggregate(acc: f64, strength: f64) -> f64;
}
struct MinAnd;
struct ProductAnd;
struct MaxAggregate;
struct SumAggregate;

// Memberships and strengths are never NaN (the engine turns a NaN input
// into the fault output before any membership), so min and max are a plain
// compare and select.
impl And for MinAnd {
    #[inline(always)]
    fn and(a: f64, b: f64) -> f64 {
        lesser(a, b)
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
        greater(acc, strength)
    }
}
impl Aggregate for SumAggregate {
    #[inline(always)]
    fn aggregate(acc: f64, strength: f64) -> f64 {
        acc + strength
    }
}

/// `$body` with `$and` and `$aggregate` naming the engine's operators as
/// types, so the body is compiled once per pair with no branch on them.
macro_rules! by_operators {
    ($engine:expr, |$and:ident, $aggregate:ident| $body:expr) => {
        match ($engine.and, $engine.aggregation) {
            (AndOperator::Min, Aggregation::Max) => {
                type $and = MinAnd;
                type $aggregate = MaxAggregate;
                $body
            }
            (AndOperator::Min, Aggregation::Sum) => {
                type $and = MinAnd;
                type $aggregate = SumAggregate;
                $body
            }
            (AndOperator::Product, Aggregation::Max) => {
                type $and = ProductAnd;
                type $aggregate = MaxAggregate;
                $body
            }
            (AndOperator::Product, Aggregation::Sum) => {
                type $and = ProductAnd;
                type $aggregate = SumAggregate;
                $body
            }
        }
    };
}

impl FuzzyEngine {
    /// Buffers sized for this engine, to pass to [`FuzzyEngine::evaluate`].
    pub fn evaluation(&self) -> Evaluation {
        Evaluation {
            memberships: Box::new([0.0; MAX_TERMS]),
            term_count: self.terms.len(),
            strengths: vec![0.0; self.output_values.len().max(MAX_FIXED_OUTPUTS)],
            output_count: self.output_values.len(),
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

    /// The code that evaluates this rule base.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The same rule base evaluated from its tables, as any rule base
    /// loaded at run time is, even where it is the compiled one (to compare
    /// the two): [`Kernel::FixedSize`] where the rule base fits a size
    /// class, else [`Kernel::General`].
    pub fn general(mut self) -> Self {
        self.kernel = self.table_kernel();
        self
    }

    /// The same rule base evaluated by the unbounded tables
    /// ([`Kernel::General`]) whatever its size (to compare them with the
    /// other kernels).
    pub fn unbounded(mut self) -> Self {
        self.kernel = Kernel::General;
        self
    }

    /// Lays the rule base out in fixed-size tables if it fits a size class;
    /// called once by validation, before [`FuzzyEngine::select_kernel`].
    pub(crate) fn build_fixed(&mut self) {
        self.fixed = FixedKernel::build(&RuleBaseParts {
            inputs: &self.inputs,
            terms: &self.terms,
            rule_terms: &self.rule_terms,
            output_rule_ends: &self.output_rule_ends,
            output_values: &self.output_values,
        });
    }

    /// The tables kernel for this rule base: the fixed-size ones where it
    /// fits them.
    fn table_kernel(&self) -> Kernel {
        if self.fixed.is_some() {
            Kernel::FixedSize
        } else {
            Kernel::General
        }
    }

    /// The kernel for this engine's numbers: the compiled paper rule base
    /// when they are exactly its numbers, else its tables
    /// ([`FuzzyEngine::general`]).
    pub(crate) fn select_kernel(&self) -> Kernel {
        use super::compiled_paper as paper;
        let same = self.inputs.len() == paper::INPUTS
            && self.terms.len() == paper::TERMS
            && self.output_values.len() == paper::OUTPUTS
            && self
                .inputs
                .iter()
                .zip(paper::UNIVERSES)
                .all(|(i, (min, max))| i.min == min && i.max == max)
            && self
                .terms
                .iter()
                .zip(paper::CORNERS)
                .all(|(t, corners)| t.corners == corners)
            && self.rule_terms == paper::RULE_TERMS
            && self.output_rule_ends == paper::OUTPUT_RULE_ENDS
            && self.output_values == paper::OUTPUT_VALUES;
        if same {
            Kernel::CompiledPaper
        } else {
            self.table_kernel()
        }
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
        let output = if inputs.len() < self.inputs.len() {
            None
        } else {
            let (memberships, strengths) = (&mut *eval.memberships, &mut eval.strengths[..]);
            debug_assert!(strengths.len() >= self.output_values.len().max(MAX_FIXED_OUTPUTS));
            by_operators!(self, |A, G| self.inspected::<A, G>(
                inputs,
                memberships,
                strengths
            ))
        };
        match output {
            Some(output) => {
                eval.fault = false;
                eval.output = output;
                output
            }
            None => self.fault(eval),
        }
    }

    /// The output [`FuzzyEngine::evaluate`] gives for `inputs`, without the
    /// memberships and strengths: for callers that do not read them, which
    /// then cost nothing to write. The same output to the bit.
    ///
    /// Allocation-free. A rule base too large for the fixed-size tables
    /// ([`Kernel::General`]) keeps its memberships in a buffer on the stack,
    /// cleared each call, so there `evaluate` with a kept [`Evaluation`] is
    /// as fast.
    pub fn output(&self, inputs: &[f64]) -> f64 {
        debug_assert_eq!(inputs.len(), self.inputs.len(), "one value per input");
        let output = if inputs.len() < self.inputs.len() {
            None
        } else {
            by_operators!(self, |A, G| self.uninspected::<A, G>(inputs))
        };
        output.unwrap_or(self.output_values[self.fault_output])
    }

    /// [`FuzzyEngine::evaluate`] for one pair of operators, by the engine's
    /// kernel.
    #[inline(always)]
    fn inspected<A: And, G: Aggregate>(
        &self,
        inputs: &[f64],
        memberships: &mut [f64; MAX_TERMS],
        strengths: &mut [f64],
    ) -> Option<f64> {
        match self.kernel {
            Kernel::CompiledPaper => {
                self.compiled_paper::<A, G, true>(inputs, memberships, strengths)
            }
            Kernel::FixedSize => self.fixed_size::<A, G, true>(inputs, memberships, strengths),
            Kernel::General => self.tables::<A, G, true>(inputs, memberships, strengths),
        }
    }

    /// [`FuzzyEngine::output`] for one pair of operators, by the engine's
    /// kernel.
    #[inline(always)]
    fn uninspected<A: And, G: Aggregate>(&self, inputs: &[f64]) -> Option<f64> {
        match self.kernel {
            Kernel::CompiledPaper => self.compiled_paper::<A, G, false>(inputs, &mut [], &mut []),
            Kernel::FixedSize => self.fixed_size::<A, G, false>(inputs, &mut [], &mut []),
            Kernel::General => {
                let mut memberships = [0.0; MAX_TERMS];
                self.tables::<A, G, false>(inputs, &mut memberships, &mut [])
            }
        }
    }

    /// The compiled paper rule base; `None` for a NaN input. Writes the
    /// memberships and strengths when `INSPECT`.
    #[inline(always)]
    fn compiled_paper<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        inputs: &[f64],
        memberships: &mut [f64],
        strengths: &mut [f64],
    ) -> Option<f64> {
        use super::compiled_paper as paper;
        let x = checked_inputs::<{ paper::INPUTS }>(inputs)?;
        let (mu, s, output) = paper::evaluate::<A, G>(x);
        if INSPECT {
            if let Some(slots) = memberships.first_chunk_mut::<{ paper::TERMS }>() {
                *slots = mu;
            }
            if let Some(slots) = strengths.first_chunk_mut::<{ paper::OUTPUTS }>() {
                *slots = s;
            }
        }
        Some(output)
    }

    /// The fixed-size tables (the unbounded ones should an engine have
    /// none, which validation never makes); `None` for a NaN input.
    #[inline(always)]
    fn fixed_size<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        inputs: &[f64],
        memberships: &mut [f64],
        strengths: &mut [f64],
    ) -> Option<f64> {
        match &self.fixed {
            Some(fixed) => fixed.evaluate::<A, G, INSPECT>(inputs, memberships, strengths),
            None => {
                let mut scratch = [0.0; MAX_TERMS];
                let output = self.tables::<A, G, INSPECT>(inputs, &mut scratch, strengths);
                if INSPECT {
                    for (slot, &m) in memberships.iter_mut().zip(&scratch) {
                        *slot = m;
                    }
                }
                output
            }
        }
    }

    /// The unbounded tables; `None` for a NaN input. Leaves the memberships
    /// in `memberships` whatever `INSPECT`, and writes the strengths when
    /// `INSPECT`.
    #[inline(always)]
    fn tables<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        inputs: &[f64],
        memberships: &mut [f64; MAX_TERMS],
        strengths: &mut [f64],
    ) -> Option<f64> {
        // Clamp every input first, then run one flat loop over all terms:
        // fewer, longer loops than a loop of loops, which matters at ~20 ns.
        let mut clamped = [0.0; MAX_INPUTS];
        for ((slot, variable), &x) in clamped.iter_mut().zip(&self.inputs).zip(inputs) {
            if x.is_nan() {
                return None;
            }
            *slot = x.clamp(variable.min, variable.max);
        }
        for ((mu, term), &input) in memberships
            .iter_mut()
            .zip(&self.terms)
            .zip(&self.term_inputs)
        {
            // MAX_INPUTS is a power of two and validation keeps inputs below
            // it, so the mask changes nothing and spares the bounds check.
            *mu = term.membership(clamped[usize::from(input) & (MAX_INPUTS - 1)]);
        }
        Some(self.fire::<A, G, INSPECT>(memberships, strengths))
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
    fn fire<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        mu: &[f64; MAX_TERMS],
        strengths: &mut [f64],
    ) -> f64 {
        match self.inputs.len() {
            1 => self.fire_n::<A, G, INSPECT, 1>(mu, strengths),
            2 => self.fire_n::<A, G, INSPECT, 2>(mu, strengths),
            3 => self.fire_n::<A, G, INSPECT, 3>(mu, strengths),
            n => self.fire_any::<A, G, INSPECT>(mu, strengths, n),
        }
    }

    #[inline(always)]
    fn fire_n<A: And, G: Aggregate, const INSPECT: bool, const N: usize>(
        &self,
        mu: &[f64; MAX_TERMS],
        strengths: &mut [f64],
    ) -> f64 {
        let (rules, _) = self.rule_terms.as_chunks::<N>();
        self.fire_groups::<INSPECT, _>(mu, strengths, |mu, group_start, group_end| {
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

    fn fire_any<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        mu: &[f64; MAX_TERMS],
        strengths: &mut [f64],
        n: usize,
    ) -> f64 {
        self.fire_groups::<INSPECT, _>(mu, strengths, |mu, group_start, group_end| {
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
    /// output term's group of rules, stores the strengths (when `INSPECT`)
    /// and returns their weighted average (paper Eq. 7), summed in term
    /// order from 0.0 so the result is reproducible to the last bit.
    #[inline(always)]
    fn fire_groups<const INSPECT: bool, F: Fn(&[f64; MAX_TERMS], usize, usize) -> f64>(
        &self,
        mu: &[f64; MAX_TERMS],
        strengths: &mut [f64],
        group_strength: F,
    ) -> f64 {
        let mut numerator = 0.0;
        let mut denominator = 0.0;
        let mut start = 0;
        for (o, (&end, &value)) in self
            .output_rule_ends
            .iter()
            .zip(&self.output_values)
            .enumerate()
        {
            let end = end as usize;
            let strength = group_strength(mu, start, end);
            start = end;
            if INSPECT && let Some(slot) = strengths.get_mut(o) {
                *slot = strength;
            }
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
