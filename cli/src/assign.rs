//! `csa assign`: draw or read targets and assign them to the robots.

use csa_core::assignment::Conflict;
use csa_core::scenario::plane_radius_mm;
use csa_core::targets::catalog::CatalogReport;
use csa_core::{
    AssignmentOptions, Catalog, Configuration, Distribution, Field, FocalPlane, Park, PlateScale,
    ReachOptions, Scenario, ScenarioSpec, SiteKind, StartKind, Strategy, Target, assign,
};
use serde_json::json;

use crate::layout;

/// Assign targets to robots: the paper's random scenarios (one reachable
/// target per robot) or a sky catalog projected onto the focal plane.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  csa assign --layout bench19 --targets uniform --seed 1\n  csa assign --layout hex:500 --targets normal --seed 7 --strategy nearest --json\n  csa assign --layout bench19 --targets catalog:lrg.csv --field-centre 150.1,2.2 --plate-scale lco"
)]
pub struct Args {
    /// `bench19`, `hex:N`, or a layout CSV file.
    #[arg(long, default_value = "bench19")]
    layout: String,
    /// Robot geometry preset: `bench` or `sdss-v`.
    #[arg(long, default_value = "bench")]
    geometry: String,
    /// `uniform`, `normal` (a scenario per seed), or `catalog:FILE.csv`.
    #[arg(long, default_value = "uniform")]
    targets: String,
    /// Seed of the scenario.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start configuration of a scenario: `previous` or `folded`.
    #[arg(long, default_value = "previous")]
    start: String,
    /// `optimal`, `nearest` or `max-distribution`.
    #[arg(long, default_value = "optimal")]
    strategy: String,
    /// Robots without a target: `fold` or `stay`.
    #[arg(long, default_value = "fold")]
    park: String,
    /// Field centre for a catalog, `RA,DEC` in degrees.
    #[arg(long, value_name = "RA,DEC")]
    field_centre: Option<String>,
    /// Plate scale for a catalog: `apo`, `lco` or mm per degree.
    #[arg(long, default_value = "apo")]
    plate_scale: String,
    /// Field rotation for a catalog (degrees, counter-clockwise).
    #[arg(long, default_value_t = 0.0)]
    rotation: f64,
    /// Robot ids to mark disabled (comma separated).
    #[arg(long, value_delimiter = ',')]
    disabled: Vec<u32>,
    /// Apply the paper's disabled-robot side constraint.
    #[arg(long)]
    disabled_far_side: bool,
    /// Smallest distance between adjacent assigned fibres (mm).
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_ENVELOPE_MM)]
    envelope: f64,
    /// The most matching-and-repair rounds.
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_MAX_ROUNDS)]
    rounds: usize,
    /// Stop the rounds after this many in a row without a better outcome.
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_PATIENCE_ROUNDS)]
    patience: usize,
    /// Run this many scenarios (seeds SEED, SEED+1, ...) and print a summary.
    #[arg(long, default_value_t = 1)]
    trials: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<(), String> {
    let geometry = layout::geometry(&args.geometry)?;
    let layout = layout::load(&args.layout)?
        .with_kind(&args.disabled, SiteKind::Disabled)
        .map_err(|unknown| format!("no robot with id {unknown:?} in the layout"))?;
    let plane = FocalPlane::new(&layout, geometry);
    let strategy = Strategy::parse(&args.strategy).ok_or_else(|| {
        format!(
            "unknown strategy {:?}; expected optimal, nearest or max-distribution",
            args.strategy
        )
    })?;
    let park = match args.park.as_str() {
        "fold" => Park::Fold,
        "stay" => Park::Stay,
        other => return Err(format!("unknown park {other:?}; expected fold or stay")),
    };
    let reach = ReachOptions {
        disabled_far_side: args.disabled_far_side,
    };
    let options = AssignmentOptions {
        strategy,
        park,
        envelope_mm: args.envelope,
        reach,
        max_rounds: args.rounds.max(1),
        patience_rounds: args.patience.max(1),
    };
    if args.trials > 1 {
        return run_trials(args, &plane, &reach, &options);
    }
    let (start, targets, source) = targets(args, args.seed, &plane, &reach)?;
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
fn run_trials(
    args: &Args,
    plane: &FocalPlane,
    reach: &ReachOptions,
    options: &AssignmentOptions,
) -> Result<(), String> {
    if args.targets.starts_with("catalog:") {
        return Err("--trials draws scenarios; it does not apply to a catalog".into());
    }
    let (mut complete, mut kept, mut wanted, mut collisions) = (0u64, 0usize, 0usize, 0usize);
    let (mut total_ms, mut max_ms, mut effort) = (0.0f64, 0.0f64, 0.0f64);
    for seed in args.seed..args.seed + args.trials {
        let (start, targets, _) = targets(args, seed, plane, reach)?;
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
        "targets": args.targets,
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
            args.targets,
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

fn targets(
    args: &Args,
    seed: u64,
    plane: &FocalPlane,
    reach: &ReachOptions,
) -> Result<(Configuration, Vec<Target>, serde_json::Value), String> {
    if let Some(path) = args.targets.strip_prefix("catalog:") {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        let catalog = Catalog::from_csv(&text).map_err(|e| format!("{path}: {e}"))?;
        let centre = args
            .field_centre
            .as_deref()
            .ok_or("a catalog needs --field-centre RA,DEC")?;
        let (ra, dec) = centre
            .split_once(',')
            .and_then(|(r, d)| Some((r.trim().parse::<f64>().ok()?, d.trim().parse::<f64>().ok()?)))
            .filter(|(r, d)| r.is_finite() && d.is_finite() && (-90.0..=90.0).contains(d))
            .ok_or_else(|| format!("--field-centre {centre:?}: expected RA,DEC in degrees"))?;
        let scale = PlateScale::parse(&args.plate_scale).ok_or_else(|| {
            format!(
                "--plate-scale {:?}: expected apo, lco or mm per degree",
                args.plate_scale
            )
        })?;
        let mut field = if scale == PlateScale::LCO {
            Field::lco(ra, dec)
        } else {
            Field::apo(ra, dec)
        };
        field.plate_scale = scale;
        field.rotation_deg = args.rotation;
        let start = Configuration::folded(plane.len());
        let (targets, report): (Vec<Target>, CatalogReport) =
            catalog.reachable_targets(&field, plane, &start, reach);
        let source = json!({ "kind": "catalog", "file": path, "report": report });
        return Ok((start, targets, source));
    }
    let radius = plane_radius_mm(plane);
    let distribution = match args.targets.as_str() {
        "uniform" => Distribution::uniform_for(radius),
        "normal" => Distribution::normal_for(radius),
        other => {
            return Err(format!(
                "unknown targets {other:?}; expected uniform, normal or catalog:FILE.csv"
            ));
        }
    };
    let start = match args.start.as_str() {
        "previous" => StartKind::Previous,
        "folded" => StartKind::Folded,
        other => {
            return Err(format!(
                "unknown start {other:?}; expected previous or folded"
            ));
        }
    };
    let spec = ScenarioSpec {
        distribution,
        start,
        envelope_mm: args.envelope,
        ..ScenarioSpec::uniform(plane, seed)
    };
    let s = Scenario::generate(plane, &spec).map_err(|e| e.to_string())?;
    let source = json!({
        "kind": args.targets,
        "seed": seed,
        "draws": s.draws,
        "rejected_draws": s.rejected_draws,
        "fingerprint": format!("{:016x}", s.fingerprint()),
    });
    Ok((s.start, s.targets, source))
}
