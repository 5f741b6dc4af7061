//! The options `csa assign` and `csa plan` share: the plane, the targets
//! and the assignment, turned into core types with one-line errors.

use csa_core::scenario::plane_radius_mm;
use csa_core::targets::catalog::CatalogReport;
use csa_core::{
    AssignmentOptions, Catalog, Configuration, Distribution, Field, FocalPlane, Park, PlateScale,
    ReachOptions, Scenario, ScenarioSpec, SiteKind, StartKind, Strategy, Target,
};
use serde_json::json;

use crate::layout;

/// Which focal plane.
#[derive(Debug, clap::Args)]
pub struct PlaneArgs {
    /// `bench19`, `hex:N`, or a layout CSV file.
    #[arg(long, default_value = "bench19")]
    pub layout: String,
    /// Robot geometry preset: `bench` or `sdss-v`.
    #[arg(long, default_value = "bench")]
    pub geometry: String,
    /// Robot ids that are disabled (comma separated): they stay where they
    /// are and are obstacles.
    #[arg(long, value_delimiter = ',')]
    pub disabled: Vec<u32>,
}

impl PlaneArgs {
    /// The plane, with the disabled robots marked.
    pub fn plane(&self) -> Result<FocalPlane, String> {
        let geometry = layout::geometry(&self.geometry)?;
        let layout = layout::load(&self.layout)?
            .with_kind(&self.disabled, SiteKind::Disabled)
            .map_err(|unknown| format!("no robot with id {unknown:?} in the layout"))?;
        Ok(FocalPlane::new(&layout, geometry))
    }
}

/// Where the targets come from.
#[derive(Debug, clap::Args)]
pub struct TargetArgs {
    /// `uniform`, `normal` (a scenario per seed), or `catalog:FILE.csv`.
    #[arg(long, default_value = "uniform")]
    pub targets: String,
    /// Seed of the scenario.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Start configuration of a scenario: `previous` (the previous
    /// observation's targets) or `folded`.
    #[arg(long, default_value = "previous")]
    pub start: String,
    /// Field centre for a catalog, `RA,DEC` in degrees.
    #[arg(long, value_name = "RA,DEC")]
    pub field_centre: Option<String>,
    /// Plate scale for a catalog: `apo`, `lco` or mm per degree.
    #[arg(long, default_value = "apo")]
    pub plate_scale: String,
    /// Field rotation for a catalog (degrees, counter-clockwise).
    #[arg(long, default_value_t = 0.0)]
    pub rotation: f64,
}

/// How targets are given to robots.
#[derive(Debug, clap::Args)]
pub struct AssignArgs {
    /// `optimal`, `nearest` or `max-distribution`.
    #[arg(
        long = "assignment",
        visible_alias = "strategy",
        default_value = "optimal"
    )]
    pub strategy: String,
    /// Robots without a target: `fold` or `stay`.
    #[arg(long, default_value = "fold")]
    pub park: String,
    /// Apply the paper's disabled-robot side constraint.
    #[arg(long)]
    pub disabled_far_side: bool,
    /// Smallest distance between adjacent assigned fibres (mm).
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_ENVELOPE_MM)]
    pub envelope: f64,
    /// The most matching-and-repair rounds.
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_MAX_ROUNDS)]
    pub rounds: usize,
    /// Stop the rounds after this many in a row without a better outcome.
    #[arg(long, default_value_t = csa_core::assignment::DEFAULT_PATIENCE_ROUNDS)]
    pub patience: usize,
}

impl AssignArgs {
    /// The assignment options.
    pub fn options(&self) -> Result<AssignmentOptions, String> {
        let strategy = Strategy::parse(&self.strategy).ok_or_else(|| {
            format!(
                "unknown assignment {:?}; expected optimal, nearest or max-distribution",
                self.strategy
            )
        })?;
        let park = match self.park.as_str() {
            "fold" => Park::Fold,
            "stay" => Park::Stay,
            other => return Err(format!("unknown park {other:?}; expected fold or stay")),
        };
        Ok(AssignmentOptions {
            strategy,
            park,
            envelope_mm: envelope_mm(self.envelope)?,
            reach: ReachOptions {
                disabled_far_side: self.disabled_far_side,
            },
            max_rounds: self.rounds.max(1),
            patience_rounds: self.patience.max(1),
        })
    }
}

/// The start configuration and the targets for `seed`, and where they came
/// from (JSON, for the output).
pub fn targets(
    args: &TargetArgs,
    seed: u64,
    plane: &FocalPlane,
    options: &AssignmentOptions,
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
        if !args.rotation.is_finite() {
            return Err(format!("--rotation must be finite, got {}", args.rotation));
        }
        let mut field = if scale == PlateScale::LCO {
            Field::lco(ra, dec)
        } else {
            Field::apo(ra, dec)
        };
        field.plate_scale = scale;
        field.rotation_deg = args.rotation;
        let start = Configuration::folded(plane.len());
        let (targets, report): (Vec<Target>, CatalogReport) =
            catalog.reachable_targets(&field, plane, &start, &options.reach);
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
        envelope_mm: options.envelope_mm,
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

/// `--envelope` checked: the smallest distance between adjacent fibres
/// (mm), zero or more.
pub fn envelope_mm(value: f64) -> Result<f64, String> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(format!("--envelope must be zero or more mm, got {value}"))
    }
}
