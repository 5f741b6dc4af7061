//! `csa`: the command line of the completeness seeker algorithm.
//!
//! At this stage it inspects and writes focal-plane layouts and assigns
//! targets; planning, checking, experiments and benchmarks come with the
//! planner.

mod assign;
mod layout;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "csa",
    version,
    about = "Plan and check astrobot coordination (completeness seeker algorithm)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Layout(layout::Args),
    Assign(assign::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Layout(args) => layout::run(&args),
        Command::Assign(args) => assign::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("csa: {message}");
            ExitCode::FAILURE
        }
    }
}
