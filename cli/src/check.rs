//! `csa check`: verify a plan file or a controller trajectory file
//! independently of the planner that made it.

use std::path::PathBuf;
use std::process::ExitCode;

use csa_core::verify::{VerifyOptions, verify};
use csa_core::{Configuration, PlanDocument, Trajectory};
use serde_json::json;

use crate::inputs::PlaneArgs;

/// Verify a plan file (`csa plan --out`) or a positioner controller
/// trajectory (JSON) against a focal plane: arm collisions over the whole
/// motion, fiducials, joint ranges, speeds. A plan file carries its start
/// configuration and must have been made for this plane; in a controller
/// file, robots not in the file stay folded and robots in it start at
/// their first points. Exits 1 on any violation.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa check plan.json --layout bench19\n  csa check moves.json --layout bench19\n  csa check moves.json --layout plane.csv --geometry sdss-v --json"
)]
pub struct Args {
    /// A plan file, or a controller trajectory:
    /// `{"<id>": {"alpha": [[deg, s], ...], "beta": [[deg, s], ...]}}`.
    file: PathBuf,
    #[command(flatten)]
    plane: PlaneArgs,
    /// The most an arm point may move between two checks near contact (mm).
    #[arg(long, default_value_t = 0.05)]
    step: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<ExitCode, String> {
    let plane = args.plane.plane()?;
    let path = args.file.display();
    let text = std::fs::read_to_string(&args.file).map_err(|e| format!("{path}: {e}"))?;
    if !(args.step.is_finite() && args.step > 0.0) {
        return Err(format!(
            "--step must be a positive number of mm, got {}",
            args.step
        ));
    }
    let (start, trajectory) = if PlanDocument::names_a_format(&text) {
        let doc = PlanDocument::from_json(&text).map_err(|e| format!("{path}: {e}"))?;
        doc.check_plane(&plane)
            .map_err(|e| format!("{path}: {e} (--layout {})", args.plane.layout))?;
        (doc.start, doc.plan.trajectory)
    } else {
        let trajectory =
            Trajectory::from_controller_json(&text).map_err(|e| format!("{path}: {e}"))?;
        let mut start = Configuration::folded(plane.len());
        for r in &trajectory.robots {
            if let Some(i) = plane.index_of(r.robot) {
                start.angles[i] = r.at(0.0);
            }
        }
        (start, trajectory)
    };
    let options = VerifyOptions {
        max_step_mm: args.step,
        ..VerifyOptions::default()
    };
    let report = verify(&plane, &start, &trajectory, &options);
    if args.json {
        println!("{}", json!(report));
    } else {
        println!(
            "{}: {} robots moving for {:.2} s; minimum clearance {:.3} mm at {:.2} s{}",
            path,
            trajectory.robots.len(),
            report.duration_s,
            report.min_clearance_mm,
            report.min_clearance_t_s,
            report
                .min_clearance_between
                .as_deref()
                .map(|b| format!(" ({b})"))
                .unwrap_or_default()
        );
        for v in &report.violations {
            println!("  violation: {}", json!(v));
        }
        println!("{}", if report.ok { "ok" } else { "FAILED" });
    }
    Ok(if report.ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
