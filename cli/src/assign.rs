//! `csa assign`: draw or read targets and assign them to the robots.

use csa_core::assignment::Conflict;
use csa_core::{AssignmentOptions, FocalPlane, assign};
use serde_json::json;

use crate::inputs::{self, AssignArgs, PlaneArgs, TargetArgs};

/// Assign targets to robots: the paper's random scenarios (one reachable
/// target per robot) or a sky catalog projected onto the focal plane.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa assign --layout bench19 --targets uniform --seed 1\n  csa assign --layout hex:500 --targets normal --seed 7 --assignment nearest --json\n  csa assign --layout bench19 --targets catalog:lrg.csv --field-centre 150.1,2.2 --plate-scale lco"
)]
pub struct Args {
    #[command(flatten)]
    plane: PlaneArgs,
    #[command(flatten)]
    targets: TargetArgs,
    #[command(flatten)]
    assignment: AssignArgs,
    /// Run this many scenarios (seeds SEED, SEED+1, ...) and print a summary.
    #[arg(long, default_value_t = 1)]
    trials: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<(), String> {
    let plane = args.plane.plane()?;
    let options = args.assignment.options()?;
    let strategy = options.strategy;
    if args.trials > 1 {
        return run_trials(args, &plane, &options);
    }
    let (start, targets, source) =
        inputs::targets(&args.targets, args.targets.seed, &plane, &options)?;
    let a = assign(&plane, &start, &targets, &options).map_err(|e| e.to_string())?;
    let collisions = plane.collisions(&a.final_configuration()).len();
    if args.json {
        let out = json!({
            "robots": plane.len(),
            "targets": targets.len(),
            "strategy": strategy.as_str(),
            "targets_assigned": a.assigned,
            "total_priority": a.total_priority,
            "total_effort_s": a.total_effort_s,
            "given_up": a.given_up,
            "unreachable": a.unreachable.len(),
            "orphans": a.orphans.len(),
            "components": a.components,
            "largest_component": a.largest_component,
            "repair_rounds": a.repair_rounds,
            "collisions": collisions,
            "source": source,
        });
        println!("{out}");
    } else {
        println!(
            "{} robots, {} targets ({})",
            plane.len(),
            targets.len(),
            source["kind"].as_str().unwrap_or("")
        );
        println!(
            "{}: {} targets assigned, total priority {}, total effort {:.2} s",
            strategy.as_str(),
            a.assigned,
            a.total_priority,
            a.total_effort_s
        );
        println!(
            "{} given up in conflict repair, {} unreachable, {} orphans; final configuration: {} collisions",
            a.given_up.len(),
            a.unreachable.len(),
            a.orphans.len(),
            collisions
        );
        for g in &a.given_up {
            println!(
                "  target {} of robot {}: {}",
                g.target_id,
                g.robot,
                describe(&g.conflict)
            );
        }
    }
    Ok(())
}

/// A conflict in words.
fn describe(c: &Conflict) -> String {
    match c {
        Conflict::Collision { with } => format!("its arm would hit robot {with}'s"),
        Conflict::Envelope { with, distance_mm } => {
            format!("its fibre would be {distance_mm:.2} mm from robot {with}'s")
        }
        Conflict::Displaced => "moved around a conflict nearby, no robot left for it".into(),
    }
}

/// Many scenarios: how often the assignment is complete, how many targets it
/// keeps, how long it takes (wall clock, this machine, one thread).
fn run_trials(args: &Args, plane: &FocalPlane, options: &AssignmentOptions) -> Result<(), String> {
    if args.targets.targets.starts_with("catalog:") {
        return Err("--trials draws scenarios; it does not apply to a catalog".into());
    }
    let (mut complete, mut kept, mut wanted, mut collisions) = (0u64, 0usize, 0usize, 0usize);
    let (mut total_ms, mut max_ms, mut effort) = (0.0f64, 0.0f64, 0.0f64);
    let first = args.targets.seed;
    for seed in first..first + args.trials {
        let (start, targets, _) = inputs::targets(&args.targets, seed, plane, options)?;
        let clock = std::time::Instant::now();
        let a =
            assign(plane, &start, &targets, options).map_err(|e| format!("seed {seed}: {e}"))?;
        let ms = clock.elapsed().as_secs_f64() * 1e3;
        total_ms += ms;
        max_ms = max_ms.max(ms);
        collisions += plane.collisions(&a.final_configuration()).len();
        complete += u64::from(a.assigned == targets.len());
        kept += a.assigned;
        wanted += targets.len();
        effort += a.total_effort_s;
    }
    let n = args.trials as f64;
    let summary = json!({
        "trials": args.trials,
        "robots": plane.len(),
        "strategy": options.strategy.as_str(),
        "targets": args.targets.targets,
        "complete": complete,
        "targets_kept": kept,
        "targets_wanted": wanted,
        "collisions": collisions,
        "mean_effort_s": effort / n,
        "mean_ms": total_ms / n,
        "max_ms": max_ms,
    });
    if args.json {
        println!("{summary}");
    } else {
        println!(
            "{} scenarios of {} robots ({}, {}): {} complete, {} of {} targets kept, {} collisions; mean effort {:.1} s; {:.2} ms mean, {:.2} ms max per assignment",
            args.trials,
            plane.len(),
            args.targets.targets,
            options.strategy.as_str(),
            complete,
            kept,
            wanted,
            collisions,
            effort / n,
            total_ms / n,
            max_ms
        );
    }
    Ok(())
}
