//! The command line, as clap parses it.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Moving-obstacle avoidance for a wheeled robot with a 2D lidar: a fuzzy
/// speed controller, obstacle tracking, steering through gaps.
#[derive(Debug, Parser)]
#[command(name = "dodger", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate or draw the fuzzy velocity controller.
    #[command(subcommand)]
    Fuzzy(FuzzyCommand),
}

/// `dodger fuzzy ...`
#[derive(Debug, Subcommand)]
pub enum FuzzyCommand {
    /// Read `distance_mm,closing_mm` CSV rows on stdin and write
    /// `distance_mm,closing_mm,output,speed_mps` on stdout.
    Eval(FuzzyEvalArgs),
    /// Draw the control surface (output over distance and closing speed) as
    /// a heat map with contour lines.
    Surface(FuzzySurfaceArgs),
}

/// Which rule base and operators to use.
#[derive(Debug, Args)]
pub struct RuleBaseArgs {
    /// A rule-base TOML file (default: the paper's, SPEC.md section 2).
    #[arg(long, value_name = "F")]
    pub config: Option<PathBuf>,
    /// Override the rule base's operators.
    #[arg(long, value_enum)]
    pub variant: Option<FuzzyVariant>,
    /// Speed per unit of output, (m/s) per unit.
    #[arg(long, default_value_t = 0.1)]
    pub speed_scale: f64,
}

/// `dodger fuzzy eval`
#[derive(Debug, Args)]
pub struct FuzzyEvalArgs {
    /// The rule base.
    #[command(flatten)]
    pub rules: RuleBaseArgs,
}

/// `dodger fuzzy surface`
#[derive(Debug, Args)]
pub struct FuzzySurfaceArgs {
    /// The figure to write: `.png` or `.svg`.
    #[arg(long, value_name = "F.png|F.svg")]
    pub out: PathBuf,
    /// The rule base.
    #[command(flatten)]
    pub rules: RuleBaseArgs,
}

/// The AND and aggregation operators of the fuzzy engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FuzzyVariant {
    /// min AND, max aggregation (the paper's).
    MinMax,
    /// product AND, sum aggregation (monotone in both inputs).
    ProductSum,
}
