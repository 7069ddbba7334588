//! `dodger`: the product's one command. It parses the arguments and hands
//! over to the subcommand; everything else lives in the modules.

mod cli;
mod commands;
mod plot;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("dodger: {error:#}");
            commands::exit_code(&error)
        }
    }
}
