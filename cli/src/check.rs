//! `csa check`: verify a controller trajectory file independently.

use std::path::PathBuf;
use std::process::ExitCode;

use csa_core::verify::{VerifyOptions, verify};
use csa_core::{Configuration, FocalPlane, SiteKind, Trajectory};
use serde_json::json;

use crate::layout;

/// Verify a positioner controller trajectory (JSON) against a focal plane:
/// arm collisions over the whole motion, fiducials, joint ranges, speeds.
/// Robots not in the file stay folded; robots in it start at their first
/// points. Exits 1 on any violation.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa check moves.json --layout bench19\n  csa check moves.json --layout plane.csv --geometry sdss-v --json"
)]
pub struct Args {
    /// The controller trajectory: {"<id>": {"alpha": [[deg, s], ...], "beta": [[deg, s], ...]}}.
    file: PathBuf,
    /// `bench19`, `hex:N`, or a layout CSV file.
    #[arg(long, default_value = "bench19")]
    layout: String,
    /// Robot geometry preset: `bench` or `sdss-v`.
    #[arg(long, default_value = "bench")]
    geometry: String,
    /// Robot ids that are disabled (comma separated).
    #[arg(long, value_delimiter = ',')]
    disabled: Vec<u32>,
    /// The most an arm point may move between two checks near contact (mm).
    #[arg(long, default_value_t = 0.05)]
    step: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<ExitCode, String> {
    let geometry = layout::geometry(&args.geometry)?;
    let layout = layout::load(&args.layout)?
        .with_kind(&args.disabled, SiteKind::Disabled)
        .map_err(|unknown| format!("no robot with id {unknown:?} in the layout"))?;
    let plane = FocalPlane::new(&layout, geometry);
    let path = args.file.display();
    let text = std::fs::read_to_string(&args.file).map_err(|e| format!("{path}: {e}"))?;
    let trajectory = Trajectory::from_controller_json(&text).map_err(|e| format!("{path}: {e}"))?;
    if !(args.step.is_finite() && args.step > 0.0) {
        return Err(format!(
            "--step must be a positive number of mm, got {}",
            args.step
        ));
    }
    let mut start = Configuration::folded(plane.len());
    for r in &trajectory.robots {
        if let Some(i) = plane.index_of(r.robot) {
            start.angles[i] = r.at(0.0);
        }
    }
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
