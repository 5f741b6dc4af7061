//! `csa experiment SUITE`: the seed paper's experiments redone. Every
//! scenario is recorded as one JSON line as soon as it finishes; a rerun
//! skips what is recorded, a shard runs one deterministic slice, and
//! `csa merge` puts slices together.

pub mod record;
pub mod report;
pub mod store;
mod suite;
pub mod summary;

use std::collections::HashSet;
use std::path::PathBuf;

use csa_core::FocalPlane;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde_json::json;

use crate::{layout, plan};
use store::{FORMAT, Header, Writer};
use suite::Shard;

/// Run one of the paper's experiments: many seeded scenarios per case,
/// recorded one JSON line each; a summary (and with --report, Markdown
/// tables beside the paper's and SVG plots) at the end.
#[derive(Debug, clap::Args)]
#[command(after_help = "Suites:
  bench19        the 19-robot bench (Figs. 5-6: modification rounds, dl)
  populations    hex planes of 500, 1000, 3000, 5000 robots (Table 2)
  coordination   direct against two-phase coordination (Fig. 7)
  distributions  uniform against bivariate normal targets (Fig. 8)

Examples:
  csa experiment bench19 --trials 1000 --report report/
  csa experiment populations --mode condition --trials 1000 --out table2.jsonl
  csa experiment coordination --trials 200 --shard 3/8 --out coord-3.jsonl
  csa merge coord-*.jsonl --out coord.jsonl --report report/

An interrupted run resumes when run again with the same options and --out.")]
pub struct Args {
    /// `bench19`, `populations`, `coordination` or `distributions`.
    suite: String,
    /// Scenarios per case (seeds SEED, SEED+1, ...).
    #[arg(long, default_value_t = 1000)]
    trials: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// `plan` (assign, condition, coordinate, verify), `field` (the same
    /// without the fallback: what the field alone does, fast enough for the
    /// confusion matrix at 500 robots) or `condition` (assign and the
    /// completeness condition with its rounds only: Table 2).
    #[arg(long, default_value = "plan")]
    mode: String,
    /// With `--mode plan`: where a plan leaves robots short, revise the
    /// assignment (those robot-target pairs struck) and plan again, at most
    /// this many times; 0 keeps the first assignment.
    #[arg(long, default_value_t = csa_core::planner::revision::MAX_REVISIONS)]
    revisions: usize,
    /// Run the slice K of N of the suite (1-based), e.g. `--shard 2/8`.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Replace the bench (bench19, coordination, distributions): `hex:N`
    /// or a layout CSV file.
    #[arg(long)]
    layout: Option<String>,
    /// Population sizes for `populations` (comma separated).
    #[arg(long, value_delimiter = ',')]
    sizes: Vec<usize>,
    /// The field's parameters (TOML); missing keys keep their defaults.
    #[arg(long, value_name = "FILE.toml")]
    params: Option<PathBuf>,
    /// Smallest distance between adjacent fibres (mm), in the scenarios'
    /// start and targets and in the assignment.
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_ENVELOPE_MM)]
    envelope: f64,
    /// The results file (JSON lines); default `SUITE[-shard-K-of-N].jsonl`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a Markdown report with the paper's numbers and SVG plots here.
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<(), String> {
    // Every input is checked before any file is touched.
    let cases = suite::cases(&args.suite, args.layout.as_deref(), &args.sizes)?;
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    if !["plan", "field", "condition"].contains(&args.mode.as_str()) {
        return Err(format!(
            "unknown mode {:?}; expected plan, field or condition",
            args.mode
        ));
    }
    // A bound well past any real run, so that a slip of the keyboard is an
    // error and not an attempt to list 10^12 jobs.
    const MAX_TRIALS: u64 = 10_000_000;
    if args.trials == 0 || args.trials > MAX_TRIALS {
        return Err(format!(
            "--trials must be 1 to {MAX_TRIALS}, got {}",
            args.trials
        ));
    }
    if args.seed.checked_add(args.trials).is_none() {
        return Err(format!(
            "--seed {} + --trials {} passes the largest seed",
            args.seed, args.trials
        ));
    }
    for c in &cases {
        plan::coordination(&c.coordination)?;
    }
    let envelope_mm = crate::inputs::envelope_mm(args.envelope)?;
    let mut params = plan::params(args.params.as_deref())?;
    if args.mode == "field" {
        params.fallback = false;
    }
    let planes: Vec<FocalPlane> = cases
        .iter()
        .map(|c| {
            Ok(FocalPlane::new(
                &layout::load(&c.layout)?,
                layout::geometry("bench")?,
            ))
        })
        .collect::<Result<_, String>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .map_err(|e| format!("--threads {}: {e}", args.threads))?;
    let header = Header {
        format: FORMAT.into(),
        version: 1,
        suite: args.suite.clone(),
        cases,
        trials: args.trials,
        first_seed: args.seed,
        mode: args.mode.clone(),
        params,
        revisions: if args.mode == "plan" {
            args.revisions
        } else {
            0
        },
        envelope_mm,
        shard,
    };
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(match shard {
            Some(s) => format!("{}-shard-{}-of-{}.jsonl", args.suite, s.index, s.count),
            None => format!("{}.jsonl", args.suite),
        })
    });
    let (mut records, keep) = if out.exists() {
        let (found, records, keep) = store::read(&out)?;
        if found != header {
            return Err(format!(
                "{} holds another run (suite {}, {} trials from seed {}, mode {}, shard {}); give another --out or remove it",
                out.display(),
                found.suite,
                found.trials,
                found.first_seed,
                found.mode,
                found.shard.map_or("none".into(), |s| s.to_string())
            ));
        }
        (records, Some(keep))
    } else {
        (Vec::new(), None)
    };
    let done: HashSet<(String, u64)> = records.iter().map(|r| (r.case.clone(), r.seed)).collect();
    let todo: Vec<(usize, u64)> = header
        .jobs()
        .filter(|&(job, _, _)| shard.is_none_or(|s| s.takes(job)))
        .filter(|&(_, c, seed)| !done.contains(&(header.cases[c].name.clone(), seed)))
        .map(|(_, c, seed)| (c, seed))
        .collect();
    let writer = Writer::open(&out, &header, keep)?;
    if !records.is_empty() && !args.json {
        eprintln!(
            "{}: {} scenarios already recorded, {} to run",
            out.display(),
            records.len(),
            todo.len()
        );
    }
    let bar = ProgressBar::new(todo.len() as u64).with_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} scenarios, {elapsed_precise} elapsed, ETA {eta_precise}",
        )
        .expect("a valid template"),
    );
    let new: Vec<record::Record> = pool.install(|| {
        todo.par_iter()
            .map(|&(c, seed)| {
                let r = record::run(&header, c, &planes[c], seed);
                let written = writer.append(&r);
                bar.inc(1);
                written.map(|()| r)
            })
            .collect::<std::io::Result<_>>()
            .map_err(|e| format!("{}: {e}", out.display()))
    })?;
    bar.finish_and_clear();
    records.extend(new);
    header.sort(&mut records);
    finish(&header, &records, args.report.as_deref(), args.json, &out)
}

/// Summarises, prints and reports the records of a run (or merge).
pub fn finish(
    header: &Header,
    records: &[record::Record],
    report: Option<&std::path::Path>,
    json_out: bool,
    file: &std::path::Path,
) -> Result<(), String> {
    let summaries = summary::summarise(header, records);
    if let Some(dir) = report {
        report::write(dir, header, &summaries, file)?;
    }
    if json_out {
        println!(
            "{}",
            json!({ "header": header, "file": file, "cases": summaries })
        );
    } else {
        summary::print(header, &summaries);
        println!("results: {}", file.display());
        if let Some(dir) = report {
            println!("report: {}", dir.join("README.md").display());
        }
    }
    Ok(())
}
