//! The rule base in fixed-size tables, for small rule bases loaded at run
//! time: the general engine's arithmetic in its order, but with every
//! loop's trip count a constant of the size class, so the compiler unrolls
//! them and keeps the memberships and the rule strengths in registers.
//!
//! A size class is `I` inputs of at most `K` terms each, `C = K^I`
//! combinations and at most [`MAX_FIXED_OUTPUTS`] output terms. A rule base
//! fits the first class with its input count whose `K` is at least its
//! largest term count; the rest run the unbounded tables
//! ([`super::Kernel::General`]).
//!
//! Padding changes no bit of the result: a padded term has membership +0.0
//! everywhere; every combination holding one fires at +0.0 (min and product
//! with +0.0 of a value >= 0 are +0.0); such a combination aggregates into
//! output 0, where `max(s, +0.0)` and `s + 0.0` are `s` for any `s >= +0.0`.
//! The real combinations keep their order (the dense rule table is in
//! lexicographic order of the term indices, whatever the padding), so each
//! output's strength is aggregated from the same values in the same order
//! as the unbounded tables do.

use super::engine::{Aggregate, And, InputVariable, MAX_TERMS, Term, checked_inputs, membership};

/// Most output terms a rule base in fixed-size tables may have. A power of
/// two, so masking an output index keeps it in bounds without a check.
pub(crate) const MAX_FIXED_OUTPUTS: usize = 16;

/// One size class's tables: `I` inputs, `K` terms per input (padded),
/// `T` (`I * K`) term slots, `C` (`K^I`) combinations of terms, `O` output
/// slots (a power of two).
///
/// The terms' parameters are stored as a structure of arrays, one array per
/// parameter over all term slots in evaluation order (input by input), so
/// the memberships are computed several at a time from plain vector loads.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FixedTables<
    const I: usize,
    const K: usize,
    const T: usize,
    const C: usize,
    const O: usize,
> {
    /// Each input's universe.
    min: [f64; I],
    max: [f64; I],
    /// Each term slot's feet and edges; a padded slot is
    /// all zeros, which gives membership +0.0 for any finite input. (See
    /// `Term::edges`.)
    a: [f64; T],
    d: [f64; T],
    rise_slope: [f64; T],
    rise_offset: [f64; T],
    fall_slope: [f64; T],
    fall_offset: [f64; T],
    /// Each input's first term in the engine's flat list of terms.
    first_term: [usize; I],
    /// The output term each combination of terms (dense order, input 0
    /// most significant) concludes; 0 for padded combinations.
    rule_outputs: [u8; C],
    /// The output terms' values; only the first `outputs` are used.
    output_values: [f64; O],
    /// How many output terms the rule base has.
    outputs: usize,
}

/// A rule base in the tables of its size class.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum FixedKernel {
    /// One input, up to 8 terms.
    In1K8(FixedTables<1, 8, 8, 8, 8>),
    /// Two inputs, up to 3 terms each.
    In2K3(FixedTables<2, 3, 6, 9, 8>),
    /// Two inputs, up to 5 terms each.
    In2K5(FixedTables<2, 5, 10, 25, 16>),
    /// Two inputs, up to 7 terms each.
    In2K7(FixedTables<2, 7, 14, 49, 16>),
    /// Three inputs, up to 3 terms each.
    In3K3(FixedTables<3, 3, 9, 27, 16>),
    /// Three inputs, up to 5 terms each.
    In3K5(FixedTables<3, 5, 15, 125, 16>),
}

/// What the fixed-size tables are built from: the validated rule base's
/// pieces, as the engine holds them.
pub(crate) struct RuleBaseParts<'a> {
    pub(crate) inputs: &'a [InputVariable],
    pub(crate) terms: &'a [Term],
    /// Each rule's global term indices, grouped by output.
    pub(crate) rule_terms: &'a [u8],
    /// Each output's end of its group of rules.
    pub(crate) output_rule_ends: &'a [u32],
    pub(crate) output_values: &'a [f64],
}

impl FixedKernel {
    /// The tables of the first size class that fits, if any does.
    pub(crate) fn build(parts: &RuleBaseParts) -> Option<Self> {
        if parts.output_values.len() > MAX_FIXED_OUTPUTS {
            return None;
        }
        let largest = parts.inputs.iter().map(|i| i.term_names.len()).max()?;
        let outputs = parts.output_values.len();
        Some(match (parts.inputs.len(), largest) {
            (1, ..=8) if outputs <= 8 => Self::In1K8(FixedTables::build(parts)),
            (2, ..=3) if outputs <= 8 => Self::In2K3(FixedTables::build(parts)),
            (2, ..=5) => Self::In2K5(FixedTables::build(parts)),
            (2, ..=7) => Self::In2K7(FixedTables::build(parts)),
            (3, ..=3) => Self::In3K3(FixedTables::build(parts)),
            (3, ..=5) => Self::In3K5(FixedTables::build(parts)),
            _ => return None,
        })
    }

    /// Evaluates the rule base for `x` (a value per input), writing the
    /// memberships into `memberships` (the engine's flat order) and the
    /// output strengths into `strengths` when `INSPECT`; returns the output,
    /// or `None` for a NaN or a missing input.
    #[inline(always)]
    pub(crate) fn evaluate<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        x: &[f64],
        memberships: &mut [f64],
        strengths: &mut [f64],
    ) -> Option<f64> {
        match self {
            Self::In1K8(t) => t.evaluate::<A, G, INSPECT>(x, memberships, strengths),
            Self::In2K3(t) => t.evaluate::<A, G, INSPECT>(x, memberships, strengths),
            Self::In2K5(t) => t.evaluate::<A, G, INSPECT>(x, memberships, strengths),
            Self::In2K7(t) => t.evaluate::<A, G, INSPECT>(x, memberships, strengths),
            Self::In3K3(t) => t.evaluate::<A, G, INSPECT>(x, memberships, strengths),
            Self::In3K5(t) => t.evaluate::<A, G, INSPECT>(x, memberships, strengths),
        }
    }
}

impl<const I: usize, const K: usize, const T: usize, const C: usize, const O: usize>
    FixedTables<I, K, T, C, O>
{
    /// The tables of `parts`, which must fit this class (`I` inputs, at
    /// most `K` terms each, at most `O` outputs).
    fn build(parts: &RuleBaseParts) -> Self {
        debug_assert_eq!(T, I * K, "T is I * K");
        debug_assert_eq!(Some(C), K.checked_pow(I as u32), "C is K^I");
        debug_assert_eq!(parts.inputs.len(), I);
        debug_assert!(O.is_power_of_two() && parts.output_values.len() <= O);
        let mut tables = Self {
            min: [0.0; I],
            max: [0.0; I],
            a: [0.0; T],
            d: [0.0; T],
            rise_slope: [0.0; T],
            rise_offset: [0.0; T],
            fall_slope: [0.0; T],
            fall_offset: [0.0; T],
            first_term: [0; I],
            rule_outputs: [0; C],
            output_values: [0.0; O],
            outputs: parts.output_values.len(),
        };
        for (i, input) in parts.inputs.iter().enumerate() {
            tables.min[i] = input.min;
            tables.max[i] = input.max;
            tables.first_term[i] = input.first_term;
            let own = &parts.terms[input.first_term..][..input.term_names.len()];
            for (k, term) in own.iter().enumerate() {
                let slot = i * K + k;
                let [a, _, _, d] = term.corners();
                let [rise_slope, rise_offset, fall_slope, fall_offset] = term.edges();
                tables.a[slot] = a;
                tables.d[slot] = d;
                tables.rise_slope[slot] = rise_slope;
                tables.rise_offset[slot] = rise_offset;
                tables.fall_slope[slot] = fall_slope;
                tables.fall_offset[slot] = fall_offset;
            }
        }
        tables.output_values[..parts.output_values.len()].copy_from_slice(parts.output_values);
        let mut start = 0;
        for (output, &end) in parts.output_rule_ends.iter().enumerate() {
            let end = end as usize;
            for rule in parts.rule_terms[start * I..end * I].chunks_exact(I) {
                let combination = rule.iter().zip(parts.inputs).fold(0, |c, (&t, input)| {
                    c * K + (usize::from(t) - input.first_term)
                });
                tables.rule_outputs[combination] = output as u8;
            }
            start = end;
        }
        tables
    }

    #[inline(always)]
    fn evaluate<A: And, G: Aggregate, const INSPECT: bool>(
        &self,
        x: &[f64],
        memberships: &mut [f64],
        strengths: &mut [f64],
    ) -> Option<f64> {
        let x: [f64; I] = checked_inputs(x)?;
        // Each term slot's input, clamped to its universe (no NaN here, so
        // the plain selects are exact).
        let mut at = [0.0; T];
        for (i, &value) in x.iter().enumerate() {
            let clamped = value.clamp(self.min[i], self.max[i]);
            at[i * K..][..K].fill(clamped);
        }
        let mut mu = [0.0; T];
        for t in 0..T {
            mu[t] = membership(
                at[t],
                self.a[t],
                self.d[t],
                [
                    self.rise_slope[t],
                    self.rise_offset[t],
                    self.fall_slope[t],
                    self.fall_offset[t],
                ],
            );
        }
        if INSPECT && let Some(memberships) = memberships.first_chunk_mut::<MAX_TERMS>() {
            // In input order, so a padded term's +0.0 written past an
            // input's last term is overwritten by the next input's first.
            // (Masking keeps the index in bounds without a check; it changes
            // nothing, as a class has far fewer than MAX_TERMS slots.)
            for (i, &first) in self.first_term.iter().enumerate() {
                for k in 0..K {
                    memberships[(first + k) & (MAX_TERMS - 1)] = mu[i * K + k];
                }
            }
        }

        // Each combination's firing strength, built input by input (the
        // AND folded left to right, as the unbounded tables do): after
        // input i the first K^(i+1) slots hold the combinations of inputs
        // 0..=i, written from the back so no slot is overwritten before it
        // is read.
        let mut fired = [0.0; C];
        fired[..K].copy_from_slice(&mu[..K]);
        let mut filled = K;
        for i in 1..I {
            for prefix in (0..filled).rev() {
                let partial = fired[prefix];
                for k in (0..K).rev() {
                    fired[prefix * K + k] = A::and(partial, mu[i * K + k]);
                }
            }
            filled *= K;
        }

        let mut strength = [0.0; O];
        for (&output, &f) in self.rule_outputs.iter().zip(&fired) {
            // O is a power of two above every output index: no check.
            let slot = &mut strength[usize::from(output) & (O - 1)];
            *slot = G::aggregate(*slot, f);
        }
        let mut numerator = 0.0;
        let mut denominator = 0.0;
        for (&s, &value) in strength.iter().zip(&self.output_values).take(self.outputs) {
            numerator += s * value;
            denominator += s;
        }
        // All of them, the unused ones +0.0: the evaluation has room for
        // them and shows only the rule base's.
        if INSPECT && let Some(slots) = strengths.first_chunk_mut::<O>() {
            *slots = strength;
        }
        Some(if denominator > 0.0 {
            numerator / denominator
        } else {
            0.0
        })
    }
}
