//! `csa`: the command line of the completeness seeker algorithm.
//!
//! Layouts, target assignment, planning, independent checking, the seed
//! paper's experiments (sharded and resumable) and benchmarks.

mod assign;
mod bench;
mod check;
mod experiment;
mod files;
mod inputs;
mod layout;
mod merge;
mod peak;
mod plan;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

// Counted, so that `csa bench` can report the peak heap of each stage.
#[global_allocator]
static ALLOCATOR: peak::Counting = peak::Counting;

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
    Plan(plan::Args),
    Check(check::Args),
    Experiment(experiment::Args),
    Merge(merge::Args),
    Bench(bench::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Layout(args) => layout::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Assign(args) => assign::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Plan(args) => plan::run(&args),
        Command::Check(args) => check::run(&args),
        Command::Experiment(args) => experiment::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Merge(args) => merge::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Bench(args) => bench::run(&args).map(|()| ExitCode::SUCCESS),
    };
    result.unwrap_or_else(|message| {
        eprintln!("csa: {message}");
        // Bad input is 2, so that 1 means a trajectory that failed its check.
        ExitCode::from(2)
    })
}
