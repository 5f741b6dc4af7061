//! `csa bench`: how planning time and memory grow with the number of
//! robots, one thread, release build, fixed seeds.

use std::time::Instant;

use csa_core::planner::completeness::seek;
use csa_core::planner::{CapfParams, Coordination};
use csa_core::{AssignmentOptions, FocalPlane, Layout, RobotGeometry, Scenario, ScenarioSpec};
use serde::Serialize;
use serde_json::json;

use crate::peak;

/// Time and peak heap memory of each stage (assignment, completeness
/// condition, plan and verify) on hex planes of growing size, with the
/// fitted scaling exponent (time ~ N^k). Planning is not run at a size
/// where one run would take longer than --budget: measured at a smaller
/// size, or predicted from the scaling so far.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa bench\n  csa bench --sizes 19,500,5000,20000 --repeats 3 --budget 600 --json\n\nRun the release build (cargo build --release): debug timings mean nothing."
)]
pub struct Args {
    /// Robot counts (hex planes).
    #[arg(long, value_delimiter = ',', default_values_t = [19, 100, 500, 1000, 5000, 20000])]
    sizes: Vec<usize>,
    /// Scenarios per size (seeds SEED, SEED+1, ...): the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seconds one plan may take (measured or predicted) before it is skipped.
    #[arg(long, default_value_t = 60.0)]
    budget: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// One stage at one size: median time and largest peak over the repeats.
#[derive(Clone, Debug, Serialize)]
struct Measure {
    ms: f64,
    peak_bytes: usize,
}

#[derive(Clone, Debug, Serialize)]
struct Row {
    robots: usize,
    runs: u64,
    assign: Measure,
    condition: Measure,
    /// None: skipped, an earlier size went over the budget.
    plan: Option<Measure>,
    complete: Option<u64>,
}

const STAGES: [&str; 3] = ["assign", "condition", "plan"];

pub fn run(args: &Args) -> Result<(), String> {
    if args.sizes.is_empty() || args.sizes.contains(&0) {
        return Err("--sizes needs robot counts above 0".into());
    }
    if args.repeats == 0 || args.seed.checked_add(args.repeats).is_none() {
        return Err("--repeats must be at least 1 (and --seed + --repeats a seed)".into());
    }
    if let Some(n) = args.sizes.iter().find(|&&n| n > 1_000_000) {
        return Err(format!(
            "--sizes: {n} robots is past the 1,000,000 this bench plans for"
        ));
    }
    if !(args.budget.is_finite() && args.budget > 0.0) {
        return Err(format!(
            "--budget must be positive seconds, got {}",
            args.budget
        ));
    }
    let params = CapfParams::default();
    let mut rows: Vec<Row> = Vec::new();
    let mut plan_skipped = false;
    let mut sizes = args.sizes.clone();
    sizes.sort_unstable();
    sizes.dedup();
    if !args.json {
        println!(
            "one thread, {} scenario(s) per size from seed {} (median time, largest peak heap)",
            args.repeats, args.seed
        );
        println!(
            "{:>7} | {:>12} {:>10} | {:>12} {:>10} | {:>12} {:>10} {:>9}",
            "robots", "assign ms", "MiB", "condition ms", "MiB", "plan ms", "MiB", "complete"
        );
    }
    for &n in &sizes {
        // Planning is skipped where the scaling so far predicts more than
        // the budget (exponent 2 until two sizes are measured; at least 1,
        // so a size that went over the budget stops the larger ones).
        if let Some(last) = rows.iter().rev().find(|r| r.plan.is_some()) {
            let k = fit(rows
                .iter()
                .filter_map(|r| r.plan.as_ref().map(|m| (r.robots as f64, m.ms))))
            .unwrap_or(2.0)
            .max(1.0);
            let ms = last.plan.as_ref().map_or(0.0, |m| m.ms);
            let predicted = ms * (n as f64 / last.robots as f64).powf(k);
            plan_skipped |= predicted > args.budget * 1e3;
        }
        let plane = FocalPlane::new(
            &Layout::hex(n, csa_core::layout::DEFAULT_PITCH_MM),
            RobotGeometry::paper_bench(),
        );
        let mut samples: [Vec<Measure>; 3] = Default::default();
        let mut complete = 0;
        for seed in args.seed..args.seed + args.repeats {
            let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed))
                .map_err(|e| format!("hex:{n} seed {seed}: {e}"))?;
            let (a, m) = measure(|| {
                csa_core::assign(&plane, &s.start, &s.targets, &AssignmentOptions::default())
            });
            samples[0].push(m);
            let targets = a
                .map_err(|e| format!("hex:{n} seed {seed}: {e}"))?
                .final_configuration();
            let fibres: Vec<_> = (0..plane.len())
                .map(|i| plane.pose(i, targets.angles[i]).fibre)
                .collect();
            samples[1].push(measure(|| seek(&plane, &fibres, &params)).1);
            if !plan_skipped {
                let (p, m) = measure(|| {
                    csa_core::plan(&plane, &s.start, &targets, Coordination::Direct, &params)
                });
                let p = p.map_err(|e| format!("hex:{n} seed {seed}: {e}"))?;
                complete += u64::from(p.outcome.complete);
                samples[2].push(m);
            }
        }
        let [assign, condition, plan] = samples.map(|v| summarise(&v));
        let row = Row {
            robots: plane.len(),
            runs: args.repeats,
            assign: assign.expect("always measured"),
            condition: condition.expect("always measured"),
            complete: plan.as_ref().map(|_| complete),
            plan,
        };
        // Each size as soon as it is measured: long runs show progress.
        if !args.json {
            println!("{}", row_text(&row));
        }
        rows.push(row);
    }
    let exponents: Vec<_> = STAGES
        .iter()
        .map(|&stage| {
            let points: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter_map(|r| {
                    let m = match stage {
                        "assign" => Some(&r.assign),
                        "condition" => Some(&r.condition),
                        _ => r.plan.as_ref(),
                    }?;
                    Some((r.robots as f64, m.ms, m.peak_bytes as f64))
                })
                .collect();
            json!({
                "stage": stage,
                "time_exponent": fit(points.iter().map(|p| (p.0, p.1))),
                "memory_exponent": fit(points.iter().map(|p| (p.0, p.2))),
            })
        })
        .collect();
    if args.json {
        println!(
            "{}",
            json!({"seed": args.seed, "repeats": args.repeats, "sizes": rows, "scaling": exponents})
        );
        return Ok(());
    }
    for e in &exponents {
        let show = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |k| format!("{k:.2}"));
        println!(
            "{}: time ~ N^{}, memory ~ N^{}",
            e["stage"].as_str().unwrap_or(""),
            show(&e["time_exponent"]),
            show(&e["memory_exponent"])
        );
    }
    if rows.iter().any(|r| r.plan.is_none()) {
        println!(
            "plan skipped where it would take over --budget {} s (by the scaling so far)",
            args.budget
        );
    }
    Ok(())
}

/// One size as a table row.
fn row_text(r: &Row) -> String {
    let mib = |b: usize| b as f64 / (1024.0 * 1024.0);
    let plan = r.plan.as_ref().map_or_else(
        || format!("{:>12} {:>10} {:>9}", "skipped", "", ""),
        |m| {
            format!(
                "{:>12.1} {:>10.2} {:>9}",
                m.ms,
                mib(m.peak_bytes),
                format!("{}/{}", r.complete.unwrap_or(0), r.runs)
            )
        },
    );
    format!(
        "{:>7} | {:>12.2} {:>10.2} | {:>12.2} {:>10.2} | {plan}",
        r.robots,
        r.assign.ms,
        mib(r.assign.peak_bytes),
        r.condition.ms,
        mib(r.condition.peak_bytes)
    )
}

/// Runs `f`, timing it and measuring its peak heap.
fn measure<T>(f: impl FnOnce() -> T) -> (T, Measure) {
    let base = peak::reset();
    let clock = Instant::now();
    let out = f();
    let ms = clock.elapsed().as_secs_f64() * 1e3;
    (
        out,
        Measure {
            ms,
            peak_bytes: peak::since(base),
        },
    )
}

fn summarise(v: &[Measure]) -> Option<Measure> {
    if v.is_empty() {
        return None;
    }
    let mut ms: Vec<f64> = v.iter().map(|m| m.ms).collect();
    ms.sort_by(f64::total_cmp);
    Some(Measure {
        ms: ms[ms.len() / 2],
        peak_bytes: v.iter().map(|m| m.peak_bytes).max().unwrap_or(0),
    })
}

/// The least-squares slope of log y against log x: the k of y ~ x^k
/// (none with fewer than two sizes).
fn fit(points: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .filter(|&(x, y)| x > 0.0 && y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_fit_finds_a_power_law() {
        let k = super::fit(
            [10.0, 100.0, 1000.0]
                .into_iter()
                .map(|x: f64| (x, 3.0 * x.powf(1.5))),
        );
        assert!((k.unwrap() - 1.5).abs() < 1e-9);
        assert_eq!(super::fit([(10.0, 1.0)].into_iter()), None);
    }
}
