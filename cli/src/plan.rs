//! `csa plan`: one scenario or catalog field, assigned and planned with the
//! CSA, verified, summarised and written out.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use csa_core::planner::{CapfParams, Coordination, Job, PlanDocument, Progress, Revised};
use csa_core::verify::{VerifyOptions, Violation, verify};
use csa_core::{FocalPlane, assign};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use crate::inputs::{self, AssignArgs, PlaneArgs, TargetArgs};

/// Plan a coordination: targets drawn (or read from a catalog), assigned,
/// the completeness condition checked with modification rounds, the
/// robots coordinated (field, then fallback) and the result verified
/// independently. Exits 0 when the plan is complete, 1 when some robot
/// does not arrive (the plan is still collision free), 2 on bad input.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa plan --layout bench19 --seed 3\n  csa plan --layout hex:500 --targets normal --seed 7 --coordination two-phase --json\n  csa plan --layout bench19 --targets catalog:lrg.csv --field-centre 150.1,2.2 --plate-scale apo --out plan.json --fps moves.json --yaml moves.yaml\n\nA --params file is TOML with any of the CapfParams keys, e.g.\n  l1 = 1.0\n  l2 = 3.0\n  l3 = 0.1\n  envelope_mm = 7.0\n  safety_mm = 4.0\n  max_time_s = 40.0"
)]
pub struct Args {
    #[command(flatten)]
    plane: PlaneArgs,
    #[command(flatten)]
    targets: TargetArgs,
    #[command(flatten)]
    assignment: AssignArgs,
    /// `direct` or `two-phase` (fold first).
    #[arg(long, default_value = "direct")]
    coordination: String,
    /// The field's parameters (TOML); missing keys keep their defaults.
    #[arg(long, value_name = "FILE.toml")]
    params: Option<PathBuf>,
    /// Where the plan leaves robots short of their targets, revise the
    /// assignment (those robot-target pairs struck) and plan again, at most
    /// this many times; 0 keeps the first assignment.
    #[arg(long, default_value_t = csa_core::planner::revision::MAX_REVISIONS)]
    revisions: usize,
    /// Write the plan (inputs, trajectory, outcome, verification) as JSON;
    /// `csa check` reads it.
    #[arg(long, value_name = "plan.json")]
    out: Option<PathBuf>,
    /// Write the paper's trajectory file: per astrobot, joint velocity
    /// commands at the temporal step.
    #[arg(long, value_name = "FILE")]
    yaml: Option<PathBuf>,
    /// Write the positioner controller's trajectory JSON.
    #[arg(long, value_name = "FILE")]
    fps: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// `direct` or `two-phase`.
pub fn coordination(name: &str) -> Result<Coordination, String> {
    match name {
        "direct" => Ok(Coordination::Direct),
        "two-phase" => Ok(Coordination::TwoPhase),
        other => Err(format!(
            "unknown coordination {other:?}; expected direct or two-phase"
        )),
    }
}

/// The field's parameters from a TOML file, checked.
pub fn params(path: Option<&Path>) -> Result<CapfParams, String> {
    let Some(path) = path else {
        return Ok(CapfParams::default());
    };
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: {e}"))?;
    let params: CapfParams = toml::from_str(&text)
        .map_err(|e| format!("{name}: {}", e.message().trim_end().replace('\n', " ")))?;
    params.validate().map_err(|e| format!("{name}: {e}"))?;
    Ok(params)
}

/// A line on standard error naming the stage the plan is in and how late
/// it ends so far: a plan of thousands of robots takes minutes. Hidden
/// where standard error is not a terminal (scripts, `--json` pipes).
fn stage_spinner() -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_style(
        ProgressStyle::with_template("{spinner} {elapsed} {wide_msg}").expect("a valid template"),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

pub fn run(args: &Args) -> Result<ExitCode, String> {
    let plane = args.plane.plane()?;
    let options = args.assignment.options()?;
    let coordination = coordination(&args.coordination)?;
    let params = params(args.params.as_deref())?;
    let (start, targets, source) =
        inputs::targets(&args.targets, args.targets.seed, &plane, &options)?;
    let clock = Instant::now();
    let a = assign(&plane, &start, &targets, &options).map_err(|e| e.to_string())?;
    let assignment_ms = clock.elapsed().as_secs_f64() * 1e3;
    let clock = Instant::now();
    let stage = stage_spinner();
    let observe = |p: Progress| stage.set_message(p.to_string());
    let job = Job {
        plane: &plane,
        start: &start,
        targets: &targets,
        options: &options,
        coordination,
        params: &params,
        observe: &observe,
    };
    let planned = job.plan(a, args.revisions);
    stage.finish_and_clear();
    let Revised {
        assignment: a,
        plan: p,
        revisions,
    } = planned.map_err(|e| e.to_string())?;
    let goal = a.final_configuration();
    let planning_ms = clock.elapsed().as_secs_f64() * 1e3;
    let o = &p.outcome;
    let v = &p.verification;
    let short: Vec<_> = o
        .robots
        .iter()
        .filter(|r| !r.arrived)
        .map(|r| json!({"robot": r.robot, "reason": r.reason}))
        .collect();
    // Safety first: a trajectory that does not verify is never written
    // where a controller could take it.
    if !v.ok && (args.fps.is_some() || args.yaml.is_some()) {
        return Err(format!(
            "the plan failed its verification ({} violations); no trajectory file written",
            v.violations.len()
        ));
    }
    // Files first, so that a write error leaves no summary claiming them.
    let yaml = args
        .yaml
        .as_ref()
        .map(|_| paper_yaml(&plane, &start, &p.trajectory, params.time_step_s))
        .transpose()?;
    // Each file's text is made only when asked for: a 20,000-robot plan's
    // plan document and controller file are about a gigabyte of text each,
    // and making both regardless was most of `csa plan`'s peak memory.
    if let Some(path) = &args.out {
        let doc = PlanDocument::new(&plane, &start, &goal, coordination, &params, p.clone());
        crate::files::write_atomically(path, &doc.to_json())?;
    }
    if let Some(path) = &args.fps {
        crate::files::write_atomically(path, &p.trajectory.to_controller_json())?;
    }
    if let (Some(path), Some(text)) = (&args.yaml, yaml) {
        crate::files::write_atomically(path, &text)?;
    }
    let by_field = o.robots.iter().filter(|r| r.by_field).count();
    if args.json {
        let out = json!({
            "robots": plane.len(),
            "targets": targets.len(),
            "targets_assigned": a.assigned,
            "assignment": options.strategy.as_str(),
            "coordination": args.coordination,
            "complete": o.complete,
            "arrived": o.arrived,
            "arrived_by_field": by_field,
            "not_arrived": short,
            "verified": v.ok,
            "collisions": v.violations.iter().filter(|x| matches!(x, Violation::Collision { .. } | Violation::Fiducial { .. })).count(),
            "violations": v.violations.len(),
            "min_clearance_mm": finite(o.min_clearance_mm),
            "coordination_time_s": o.coordination_time_s,
            "lower_bound_s": o.lower_bound_s,
            "time_ratio": o.time_ratio,
            "modification_rounds": o.modification_rounds,
            "condition_complete": o.condition_complete,
            "fallback_waves": o.fallback_waves,
            "fallback_from_start": o.fallback_from_start,
            "revisions": revisions,
            "assignment_ms": assignment_ms,
            "planning_ms": planning_ms,
            "source": source,
        });
        println!("{out}");
    } else {
        println!(
            "{} robots, {} targets, {} assigned ({}); {} coordination",
            plane.len(),
            targets.len(),
            a.assigned,
            options.strategy.as_str(),
            args.coordination
        );
        println!(
            "completeness condition: {} after {} modification round(s)",
            if o.condition_complete {
                "holds everywhere"
            } else {
                "fails in some neighbourhood"
            },
            o.modification_rounds
        );
        if o.fallback_from_start {
            println!(
                "{}: {} of {} robots arrived ({} fallback waves from the start \
                 configuration; the field alone brought {} in, its motion dropped)",
                if o.complete { "COMPLETE" } else { "INCOMPLETE" },
                o.arrived,
                plane.len(),
                o.fallback_waves,
                by_field
            );
        } else {
            println!(
                "{}: {} of {} robots arrived ({} by the field alone, {} fallback waves)",
                if o.complete { "COMPLETE" } else { "INCOMPLETE" },
                o.arrived,
                plane.len(),
                by_field,
                o.fallback_waves
            );
        }
        for (k, r) in revisions.iter().enumerate() {
            println!(
                "revision {}: {} robot-target pair(s) struck, {} targets assigned, {} observed{}",
                k + 1,
                r.struck.len(),
                r.assigned,
                r.observed,
                if r.complete { ", complete" } else { "" }
            );
        }
        // A few lines say what is wrong; `--json` lists every robot.
        const LISTED: usize = 20;
        for r in o.robots.iter().filter(|r| !r.arrived).take(LISTED) {
            println!(
                "  robot {} short: {}",
                r.robot,
                r.reason.as_deref().unwrap_or("")
            );
        }
        if short.len() > LISTED {
            println!(
                "  ... and {} more (--json lists them all)",
                short.len() - LISTED
            );
        }
        println!(
            "coordination {:.2} s against a lower bound of {:.2} s ({:.2}x); minimum clearance {}",
            o.coordination_time_s,
            o.lower_bound_s,
            o.time_ratio,
            if o.min_clearance_mm.is_finite() {
                format!("{:.3} mm", o.min_clearance_mm)
            } else {
                "unbounded (nothing can touch)".into()
            }
        );
        println!(
            "verification: {} ({} violations); assignment {assignment_ms:.1} ms, planning {planning_ms:.1} ms",
            if v.ok { "ok" } else { "FAILED" },
            v.violations.len()
        );
        for (flag, path) in [
            ("plan", &args.out),
            ("fps", &args.fps),
            ("yaml", &args.yaml),
        ] {
            if let Some(path) = path {
                println!("wrote {flag} {}", path.display());
            }
        }
    }
    Ok(if o.complete {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// JSON has no infinity: an unbounded clearance is `null`.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The paper's file, only if the motion it describes (the plan sampled at
/// the temporal step) verifies too: sampling can cut a corner.
fn paper_yaml(
    plane: &FocalPlane,
    start: &csa_core::Configuration,
    trajectory: &csa_core::Trajectory,
    step_s: f64,
) -> Result<String, String> {
    let sampled = trajectory.resampled(step_s);
    let report = verify(plane, start, &sampled, &VerifyOptions::default());
    if !report.ok {
        return Err(format!(
            "--yaml: sampled at {step_s} s the plan is not safe ({} violations, clearance {:.3} mm); not written",
            report.violations.len(),
            report.min_clearance_mm
        ));
    }
    let starts: Vec<_> = plane
        .robots
        .iter()
        .zip(&start.angles)
        .map(|(r, &a)| (r.id, a))
        .collect();
    Ok(trajectory.to_paper_yaml(&starts, step_s))
}
