//! A general zero-order Sugeno fuzzy engine (ALGORITHM.md section 2).
//!
//! Any number of inputs, each with triangular or trapezoidal terms over a
//! universe; singleton outputs; a complete rule table; AND by `min` or
//! `product`; aggregation by `max` or `sum`; weighted-average
//! defuzzification. Its default configuration is the paper's controller,
//! [`PAPER_RULE_BASE`] (the file `controller/fuzzy/paper.toml`).
//!
//! A rule base is read ([`rule_base`]) and validated into a [`FuzzyEngine`];
//! [`FuzzyEngine::evaluate`] then runs without allocating, writing the
//! memberships and output strengths into an [`Evaluation`] made once;
//! [`FuzzyEngine::output`] gives the same output without them, for callers
//! that do not read them.
//!
//! Three kernels evaluate a rule base ([`Kernel`]). The built-in rule base
//! also exists compiled to straight-line code ([`codegen`],
//! `compiled_paper.rs`); an engine whose rule base has exactly its numbers
//! runs that code ([`Kernel::CompiledPaper`]). Any other rule base, such as
//! one loaded at run time, is evaluated from its tables: fixed-size ones
//! when it fits a size class ([`Kernel::FixedSize`], `fixed.rs`: loops of
//! constant length over a structure of arrays, which the compiler unrolls),
//! else vectors walked by loops whose lengths come from the rule base
//! ([`Kernel::General`]). The two table kernels give the same bits as a
//! plain evaluation; the compiled code agrees with them to 1e-12 (tests
//! check both).
//!
//! ```
//! use controller::fuzzy::FuzzyEngine;
//!
//! let engine = FuzzyEngine::paper();
//! let mut eval = engine.evaluation();
//! // 250 mm away, closing at 250 mm/s: half stop, half very slow, half slow.
//! assert_eq!(engine.evaluate(&[250.0, 250.0], &mut eval), 2.0);
//! // A NaN input is a fault and gives stop.
//! assert_eq!(engine.evaluate(&[f64::NAN, 0.0], &mut eval), 0.0);
//! // The output alone, the same bits.
//! assert_eq!(engine.output(&[250.0, 250.0]), 2.0);
//! ```

pub mod codegen;
// Generated: formatted by its generator, checked by a test.
#[rustfmt::skip]
mod compiled_paper;
mod engine;
mod fixed;
pub mod rule_base;

pub use engine::{
    Aggregation, AndOperator, Evaluation, FuzzyEngine, Kernel, MAX_INPUTS, MAX_TERMS, Term,
};
pub use rule_base::PAPER_RULE_BASE;
