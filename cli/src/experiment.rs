//! `csa experiment`: the seed paper's experiment, reproduced: many seeded
//! scenarios planned with the CSA, the completeness condition's prediction
//! set against what the field alone achieves, and the modification rounds
//! counted as in the paper's Table 2.

use std::time::Instant;

use csa_core::planner::{CapfParams, Coordination, plan};
use csa_core::{AssignmentOptions, FocalPlane, Scenario, ScenarioSpec, assign};
use rayon::prelude::*;
use serde_json::json;

use crate::layout;

/// Plan many seeded scenarios and report completeness, the condition's
/// confusion matrix, modification rounds, coordination time and safety.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa experiment --layout bench19 --scenarios 1000\n  csa experiment --layout hex:500 --scenarios 100 --coordination two-phase --json"
)]
pub struct Args {
    /// `bench19`, `hex:N`, or a layout CSV file.
    #[arg(long, default_value = "bench19")]
    layout: String,
    /// Robot geometry preset: `bench` or `sdss-v`.
    #[arg(long, default_value = "bench")]
    geometry: String,
    /// Scenarios to run: seeds SEED, SEED+1, ...
    #[arg(long, default_value_t = 100)]
    scenarios: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// `direct` or `two-phase`.
    #[arg(long, default_value = "direct")]
    coordination: String,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// One scenario's result.
struct Row {
    complete: bool,
    field_complete: bool,
    predicted: bool,
    rounds: usize,
    safe: bool,
    arrived: usize,
    by_field: usize,
    ratio: f64,
    coordination_s: f64,
    plan_ms: f64,
    // Per neighbourhood: (predicted complete, every member arrived by field).
    neighbourhoods: Vec<(bool, bool)>,
}

pub fn run(args: &Args) -> Result<(), String> {
    let plane = FocalPlane::new(
        &layout::load(&args.layout)?,
        layout::geometry(&args.geometry)?,
    );
    let coordination = match args.coordination.as_str() {
        "direct" => Coordination::Direct,
        "two-phase" => Coordination::TwoPhase,
        other => {
            return Err(format!(
                "unknown coordination {other:?}: direct or two-phase"
            ));
        }
    };
    let params = CapfParams::default();
    let clock = Instant::now();
    let rows: Vec<Row> = (args.seed..args.seed + args.scenarios)
        .into_par_iter()
        .map(|seed| -> Result<Row, String> {
            let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed))
                .map_err(|e| format!("seed {seed}: {e}"))?;
            let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default())
                .map_err(|e| format!("seed {seed}: {e}"))?;
            let targets = a.final_configuration();
            let started = Instant::now();
            let p = plan(&plane, &s.start, &targets, coordination, &params)
                .map_err(|e| format!("seed {seed}: {e}"))?;
            let plan_ms = started.elapsed().as_secs_f64() * 1e3;
            let fibres: Vec<_> = (0..plane.len())
                .map(|i| plane.pose(i, targets.angles[i]).fibre)
                .collect();
            let seeking = csa_core::planner::completeness::seek(&plane, &fibres, &params);
            let neighbourhoods = (0..plane.len())
                .map(|c| {
                    let field = plane
                        .neighbourhood(c)
                        .iter()
                        .all(|&m| p.outcome.robots[m].by_field);
                    (seeking.verdicts[c].complete, field)
                })
                .collect();
            let o = &p.outcome;
            let by_field = o.robots.iter().filter(|r| r.by_field).count();
            Ok(Row {
                complete: o.complete,
                field_complete: by_field == plane.len(),
                predicted: o.condition_complete,
                rounds: o.modification_rounds,
                safe: p.verification.ok,
                arrived: o.arrived,
                by_field,
                ratio: o.time_ratio,
                coordination_s: o.coordination_time_s,
                plan_ms,
                neighbourhoods,
            })
        })
        .collect::<Result<_, _>>()?;
    let wall_s = clock.elapsed().as_secs_f64();
    let n = rows.len();
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    let mut scenario_matrix = [[0usize; 2]; 2];
    let mut neighbourhood_matrix = [[0usize; 2]; 2];
    let mut rounds = [0usize; 6];
    for r in &rows {
        scenario_matrix[usize::from(r.predicted)][usize::from(r.field_complete)] += 1;
        for &(p, f) in &r.neighbourhoods {
            neighbourhood_matrix[usize::from(p)][usize::from(f)] += 1;
        }
        rounds[r.rounds.min(5)] += 1;
    }
    let complete: Vec<&Row> = rows.iter().filter(|r| r.complete).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let ratio = mean(&complete.iter().map(|r| r.ratio).collect::<Vec<_>>());
    let coordination_s = mean(
        &complete
            .iter()
            .map(|r| r.coordination_s)
            .collect::<Vec<_>>(),
    );
    let mut times: Vec<f64> = rows.iter().map(|r| r.plan_ms).collect();
    times.sort_by(f64::total_cmp);
    let median_ms = times.get(n / 2).copied().unwrap_or(0.0);
    let robots = n * plane.len();
    let summary = json!({
        "layout": args.layout,
        "robots": plane.len(),
        "coordination": args.coordination,
        "scenarios": n,
        "first_seed": args.seed,
        "complete": count(&|r| r.complete),
        "complete_by_field_alone": count(&|r| r.field_complete),
        "unsafe": count(&|r| !r.safe),
        "robots_arrived": rows.iter().map(|r| r.arrived).sum::<usize>(),
        "robots_arrived_by_field": rows.iter().map(|r| r.by_field).sum::<usize>(),
        "robots_total": robots,
        "modification_rounds": rounds,
        "scenario_confusion": {
            "predicted_complete": {"field_complete": scenario_matrix[1][1], "field_incomplete": scenario_matrix[1][0]},
            "predicted_incomplete": {"field_complete": scenario_matrix[0][1], "field_incomplete": scenario_matrix[0][0]},
        },
        "neighbourhood_confusion": {
            "predicted_complete": {"field_complete": neighbourhood_matrix[1][1], "field_incomplete": neighbourhood_matrix[1][0]},
            "predicted_incomplete": {"field_complete": neighbourhood_matrix[0][1], "field_incomplete": neighbourhood_matrix[0][0]},
        },
        "mean_time_ratio_of_complete": ratio,
        "mean_coordination_s_of_complete": coordination_s,
        "median_plan_ms": median_ms,
        "wall_s": wall_s,
    });
    if args.json {
        println!("{summary}");
        return Ok(());
    }
    println!(
        "{} scenarios on {} ({} robots), {} coordination, seeds {}..{}",
        n,
        args.layout,
        plane.len(),
        args.coordination,
        args.seed,
        args.seed + args.scenarios
    );
    println!(
        "complete: {} (by the field alone {}), unsafe plans: {}",
        count(&|r| r.complete),
        count(&|r| r.field_complete),
        count(&|r| !r.safe)
    );
    println!(
        "robots arrived: {} of {} (by the field alone {})",
        rows.iter().map(|r| r.arrived).sum::<usize>(),
        robots,
        rows.iter().map(|r| r.by_field).sum::<usize>()
    );
    println!("modification rounds needed (0..5): {rounds:?}");
    for (name, m) in [
        ("scenarios", scenario_matrix),
        ("neighbourhoods", neighbourhood_matrix),
    ] {
        println!(
            "condition vs field alone, {name}: predicted complete {} (field complete {}, incomplete {}); predicted incomplete {} (field complete {}, incomplete {})",
            m[1][0] + m[1][1],
            m[1][1],
            m[1][0],
            m[0][0] + m[0][1],
            m[0][1],
            m[0][0]
        );
    }
    if complete.is_empty() {
        println!("complete plans: none");
    } else {
        println!(
            "complete plans: mean coordination {coordination_s:.1} s, {ratio:.2}x the kinematic lower bound"
        );
    }
    println!("plan and verify: median {median_ms:.1} ms per scenario; {wall_s:.1} s wall");
    Ok(())
}
