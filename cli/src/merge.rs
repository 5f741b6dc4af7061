//! `csa merge`: the shards of an experiment (or several partial files of
//! one run) put together into one results file, with its summary.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::experiment::{self, store};

/// Merge the results files of one experiment's shards: same suite, trials,
/// seed, mode and parameters; each scenario kept once; the merged file has
/// every record in suite order and no shard.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa merge bench19-shard-*-of-8.jsonl --out bench19.jsonl\n  csa merge a.jsonl b.jsonl --out all.jsonl --report report/ --json"
)]
pub struct Args {
    /// The results files (JSON lines) to merge.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// The merged results file.
    #[arg(long)]
    out: PathBuf,
    /// Write a Markdown report with the paper's numbers and SVG plots here.
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<(), String> {
    let mut header: Option<store::Header> = None;
    let mut records = BTreeMap::new();
    for path in &args.files {
        let (h, rs, _) = store::read(path)?;
        match &header {
            None => header = Some(h),
            Some(first) if !first.same_run(&h) => {
                return Err(format!(
                    "{}: another run than {} (suite {}, {} trials from seed {}, mode {}, or other parameters)",
                    path.display(),
                    args.files[0].display(),
                    h.suite,
                    h.trials,
                    h.first_seed,
                    h.mode
                ));
            }
            Some(_) => {}
        }
        for r in rs {
            records.entry((r.case.clone(), r.seed)).or_insert(r);
        }
    }
    let mut header = header.expect("clap requires a file");
    header.shard = None;
    let mut records: Vec<_> = records.into_values().collect();
    let expected = header.cases.len() as u64 * header.trials;
    if (records.len() as u64) < expected && !args.json {
        eprintln!(
            "csa merge: {} of the suite's {expected} scenarios present",
            records.len()
        );
    }
    header.sort(&mut records);
    store::write_all(&args.out, &header, &records)?;
    experiment::finish(
        &header,
        &records,
        args.report.as_deref(),
        args.json,
        &args.out,
    )
}
