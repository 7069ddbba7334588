//! The general engine's two table kernels on rule bases made up here, of
//! many shapes: the fixed-size tables (every size class, padded or not) and
//! the unbounded ones (rule bases beyond every class) both give, to the
//! bit, what a plain evaluation written out in this file gives; `output`
//! gives the bits of `evaluate`; neither allocates.

use controller::fuzzy::{Aggregation, AndOperator, FuzzyEngine, Kernel};

/// A rule base with `terms[i]` terms on input `i` (universe `[-100, 100]`,
/// triangles evenly spread, shoulders at both ends; one term is a
/// trapezoid covering the universe), `outputs` output terms, and the rule
/// for term indices `k` concluding output `(sum of k + 3 * k[0]) % outputs`.
fn rule_base(terms: &[usize], outputs: usize) -> String {
    let mut text = String::from("and = \"min\"\naggregation = \"max\"\nfault_output = \"o0\"\n");
    for (i, &n) in terms.iter().enumerate() {
        text += &format!("[[inputs]]\nname = \"in{i}\"\nuniverse = [-100.0, 100.0]\nterms = [\n");
        if n == 1 {
            text += "  { name = \"t0\", trapezoid = [-100.0, -100.0, 100.0, 100.0] },\n";
        } else {
            let step = 200.0 / (n - 1) as f64;
            for k in 0..n {
                let peak = -100.0 + step * k as f64;
                let (a, c) = ((peak - step).max(-100.0), (peak + step).min(100.0));
                text += &format!("  {{ name = \"t{k}\", triangle = [{a:?}, {peak:?}, {c:?}] }},\n");
            }
        }
        text += "]\n";
    }
    for o in 0..outputs {
        text += &format!(
            "[[outputs]]\nname = \"o{o}\"\nvalue = {:?}\n",
            o as f64 * 1.5 - 2.0
        );
    }
    let mut k = vec![0; terms.len()];
    loop {
        let output = (k.iter().sum::<usize>() + 3 * k[0]) % outputs;
        let when: Vec<String> = k
            .iter()
            .enumerate()
            .map(|(i, t)| format!("in{i} = \"t{t}\""))
            .collect();
        text += &format!(
            "[[rules]]\nwhen = {{ {} }}\nthen = \"o{output}\"\n",
            when.join(", ")
        );
        // The next combination, the last input fastest.
        let mut i = terms.len();
        loop {
            if i == 0 {
                return text;
            }
            i -= 1;
            k[i] += 1;
            if k[i] < terms[i] {
                break;
            }
            k[i] = 0;
        }
    }
}

fn variants() -> [(AndOperator, Aggregation); 4] {
    [
        (AndOperator::Min, Aggregation::Max),
        (AndOperator::Min, Aggregation::Sum),
        (AndOperator::Product, Aggregation::Max),
        (AndOperator::Product, Aggregation::Sum),
    ]
}

/// Output, memberships and strengths of `engine` at `x`, evaluated plainly:
/// every term's membership, every rule of the dense table (the order in
/// which the file lists them) folded into its output's strength in that
/// order, the weighted average in output order. No shortcut of the engine's.
fn plain(engine: &FuzzyEngine, text: &str, x: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
    let outputs = engine.output_values().len();
    if x.iter().any(|v| v.is_nan()) {
        let fault = engine.output_values()[0];
        let terms = (0..engine.input_count())
            .map(|i| engine.term_range(i).len())
            .sum();
        return (fault, vec![0.0; terms], vec![0.0; outputs]);
    }
    let mut mu = Vec::new();
    let mut per_input = Vec::new();
    for (i, &value) in x.iter().enumerate() {
        let (min, max) = engine.universe(i);
        let clamped = value.clamp(min, max);
        let row: Vec<f64> = (0..engine.term_names(i).len())
            .map(|k| engine.term(i, k).membership(clamped))
            .collect();
        mu.extend(&row);
        per_input.push(row);
    }
    let and = |a: f64, b: f64| match engine.and_operator() {
        AndOperator::Min => {
            if a < b {
                a
            } else {
                b
            }
        }
        AndOperator::Product => a * b,
    };
    let aggregate = |a: f64, b: f64| match engine.aggregation() {
        Aggregation::Max => {
            if a > b {
                a
            } else {
                b
            }
        }
        Aggregation::Sum => a + b,
    };
    let mut strengths = vec![0.0; outputs];
    let file: toml::Value = toml::from_str(text).expect("the rule base made above");
    for rule in file["rules"].as_array().expect("the rule base made above") {
        let when = rule["when"].as_table().expect("the rule base made above");
        let fired = (0..engine.input_count())
            .map(|i| {
                let term = when[engine.input_name(i)]
                    .as_str()
                    .expect("the rule base made above");
                let k = engine
                    .term_names(i)
                    .iter()
                    .position(|t| t == term)
                    .expect("the rule base made above");
                per_input[i][k]
            })
            .reduce(and)
            .expect("the rule base made above");
        let then = rule["then"].as_str().expect("the rule base made above");
        let o = engine
            .output_names()
            .iter()
            .position(|n| n == then)
            .expect("the rule base made above");
        strengths[o] = aggregate(strengths[o], fired);
    }
    let mut numerator = 0.0;
    let mut denominator = 0.0;
    for (s, v) in strengths.iter().zip(engine.output_values()) {
        numerator += s * v;
        denominator += s;
    }
    let output = if denominator > 0.0 {
        numerator / denominator
    } else {
        0.0
    };
    (output, mu, strengths)
}

/// Points over and beyond the universes, on corners and between them, and
/// a NaN.
fn points(inputs: usize) -> Vec<Vec<f64>> {
    let values = [
        -250.0, -100.0, -99.9, -66.0, -50.0, -33.3, -12.5, -0.0, 0.0, 7.0, 25.0, 33.4, 50.0, 71.0,
        99.0, 100.0, 1e9,
    ];
    let mut points: Vec<Vec<f64>> = (0..values.len() * 3)
        .map(|j| {
            (0..inputs)
                .map(|i| values[(j * (i + 1) + i * 5 + j / values.len()) % values.len()])
                .collect()
        })
        .collect();
    let mut fault = vec![10.0; inputs];
    fault[inputs - 1] = f64::NAN;
    points.push(fault);
    points
}

/// `engine` gives the plain evaluation's bits at every point, by
/// `evaluate` (output, memberships, strengths) and by `output`.
fn gives_the_plain_bits(engine: &FuzzyEngine, text: &str, label: &str) {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut eval = engine.evaluation();
    for x in points(engine.input_count()) {
        let (output, mu, strengths) = plain(engine, text, &x);
        let got = engine.evaluate(&x, &mut eval);
        assert_eq!(got.to_bits(), output.to_bits(), "{label} at {x:?}: output");
        assert_eq!(
            bits(eval.memberships()),
            bits(&mu),
            "{label} at {x:?}: memberships"
        );
        assert_eq!(
            bits(eval.strengths()),
            bits(&strengths),
            "{label} at {x:?}: strengths"
        );
        assert_eq!(
            engine.output(&x).to_bits(),
            output.to_bits(),
            "{label} at {x:?}: output alone"
        );
    }
}

/// Shapes (terms per input, outputs) that fit a size class: every class,
/// exactly and padded (inputs with fewer terms than the class has room
/// for), and the most outputs a class takes.
const FITTING: [(&[usize], usize); 13] = [
    (&[2], 2),
    (&[8], 8),
    (&[3, 3], 5),
    (&[2, 3], 8),
    (&[3, 3], 9),
    (&[5, 4], 7),
    (&[7, 7], 16),
    (&[1, 6], 3),
    (&[3, 3, 3], 4),
    (&[2, 3, 1], 16),
    (&[5, 5, 5], 11),
    (&[4, 2, 5], 6),
    (&[6], 1),
];

/// Shapes beyond every size class: too many terms on one input, too many
/// inputs, too many outputs.
const BEYOND: [(&[usize], usize); 4] = [(&[9], 4), (&[8, 3], 6), (&[2, 2, 2, 2], 5), (&[3, 3], 17)];

#[test]
fn rule_bases_that_fit_a_size_class_run_the_fixed_size_tables_and_give_the_plain_bits() {
    for (terms, outputs) in FITTING {
        let text = rule_base(terms, outputs);
        let engine = FuzzyEngine::parse(&text, "made.toml").unwrap();
        assert_eq!(engine.kernel(), Kernel::FixedSize, "{terms:?}, {outputs}");
        assert_eq!(engine.clone().general().kernel(), Kernel::FixedSize);
        for (and, aggregation) in variants() {
            let engine = engine.clone().with_operators(and, aggregation);
            let label = format!("{terms:?}, {outputs} outputs, {and:?}/{aggregation:?}");
            gives_the_plain_bits(&engine, &text, &label);
            let unbounded = engine.clone().unbounded();
            assert_eq!(unbounded.kernel(), Kernel::General);
            gives_the_plain_bits(&unbounded, &text, &format!("{label}, unbounded"));
        }
    }
}

#[test]
fn rule_bases_beyond_every_size_class_run_the_unbounded_tables_and_give_the_plain_bits() {
    for (terms, outputs) in BEYOND {
        let text = rule_base(terms, outputs);
        let engine = FuzzyEngine::parse(&text, "made.toml").unwrap();
        assert_eq!(engine.kernel(), Kernel::General, "{terms:?}, {outputs}");
        assert_eq!(engine.clone().general().kernel(), Kernel::General);
        for (and, aggregation) in variants() {
            let engine = engine.clone().with_operators(and, aggregation);
            let label = format!("{terms:?}, {outputs} outputs, {and:?}/{aggregation:?}");
            gives_the_plain_bits(&engine, &text, &label);
        }
    }
}

#[test]
fn neither_table_kernel_allocates_in_evaluate_or_output() {
    let one_box = allocation_counter::measure(|| drop(std::hint::black_box(Box::new(1u8))));
    assert_eq!(
        one_box.count_total, 1,
        "the counting allocator is installed"
    );
    for (terms, outputs) in [(&[3usize, 3][..], 5), (&[8, 3][..], 6)] {
        let engine = FuzzyEngine::parse(&rule_base(terms, outputs), "made.toml").unwrap();
        let mut eval = engine.evaluation();
        let x: Vec<Vec<f64>> = points(terms.len());
        let counted = allocation_counter::measure(|| {
            for x in &x {
                std::hint::black_box(engine.evaluate(x, &mut eval));
                std::hint::black_box(engine.output(x));
            }
        });
        assert_eq!(counted.count_total, 0, "{:?} allocates", engine.kernel());
    }
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "evaluate debug-asserts one value per input"
)]
fn missing_inputs_give_the_fault_output_in_every_kernel() {
    for engine in [
        FuzzyEngine::paper(),
        FuzzyEngine::paper().general(),
        FuzzyEngine::paper().unbounded(),
    ] {
        let mut eval = engine.evaluation();
        assert_eq!(engine.evaluate(&[300.0], &mut eval), 0.0);
        assert!(eval.fault());
        assert_eq!(engine.output(&[300.0]), 0.0);
        assert_eq!(engine.output(&[]), 0.0);
    }
}
