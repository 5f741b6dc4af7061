//! The page's requests to the planning worker and its replies, as JSON
//! strings through `postMessage`.

use csa_core::planner::completeness::NeighbourhoodVerdict;
use csa_core::{CapfParams, Coordination, PlanDocument};
use serde::{Deserialize, Serialize};

/// The most robots the console plans (the layout's memory and the page's
/// drawing grow with it).
pub const MAX_ROBOTS: usize = 20_000;

/// Which focal plane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LayoutChoice {
    /// The paper's 19-robot bench.
    Bench,
    /// The first `n` robots of the hex lattice.
    Hex {
        /// Robots.
        n: usize,
    },
    /// A layout file's text.
    Csv {
        /// The file's name, for messages.
        name: String,
        /// Its text.
        text: String,
    },
}

/// Where the targets come from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TargetChoice {
    /// The paper's uniform disc (a scenario per seed).
    #[default]
    Uniform,
    /// The paper's normal distribution.
    Normal,
    /// A sky catalog projected onto the plane.
    Catalog {
        /// The file's name.
        name: String,
        /// Its text (CSV with `ra,dec`).
        text: String,
        /// Field centre right ascension (deg).
        ra_deg: f64,
        /// Field centre declination (deg).
        dec_deg: f64,
        /// `apo` or `lco`.
        plate_scale: String,
    },
}

/// Everything a plan depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    /// The plane.
    pub layout: LayoutChoice,
    /// Robot ids that stay put.
    pub disabled: Vec<u32>,
    /// The targets.
    pub targets: TargetChoice,
    /// The scenario's seed.
    pub seed: u64,
    /// `optimal`, `nearest` or `max-distribution`.
    pub strategy: String,
    /// Direct or two-phase.
    pub coordination: Coordination,
    /// The field's parameters.
    pub params: CapfParams,
    /// Joint speeds, alpha and beta (deg/s).
    pub speeds_dps: (f64, f64),
    /// Smallest distance between adjacent fibres (mm), in the drawn start
    /// and targets and in the assignment (`AssignmentOptions::envelope_mm`).
    #[serde(default = "default_fibre_spacing_mm")]
    pub fibre_spacing_mm: f64,
    /// Start from these angles (plane order, deg) instead of the
    /// scenario's: the bench's current configuration, for a plan to submit.
    #[serde(default)]
    pub start: Option<Vec<csa_core::robot::JointAngles>>,
}

impl Default for Setup {
    fn default() -> Self {
        Self {
            layout: LayoutChoice::Bench,
            disabled: Vec::new(),
            targets: TargetChoice::Uniform,
            seed: 1,
            strategy: "optimal".into(),
            coordination: Coordination::Direct,
            params: CapfParams::default(),
            speeds_dps: (12.0, 12.0),
            fibre_spacing_mm: default_fibre_spacing_mm(),
            start: None,
        }
    }
}

fn default_fibre_spacing_mm() -> f64 {
    csa_core::assignment::DEFAULT_ENVELOPE_MM
}

/// A parameter swept in the explore view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// A `CapfParams` field name (`l1`, `l2`, `l3`, `envelope_mm`, ...).
    pub param: String,
    /// The values tried.
    pub values: Vec<f64>,
}

/// What the page asks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Request {
    /// Assign, check, coordinate and verify one scenario.
    Plan {
        /// The inputs.
        setup: Setup,
    },
    /// Plan `scenarios` scenarios from `setup.seed` on, direct and
    /// two-phase; with a sweep, for each value.
    Explore {
        /// The inputs (seed = the first scenario's).
        setup: Setup,
        /// Scenarios per case.
        scenarios: u32,
        /// One parameter over values, or none.
        sweep: Option<Sweep>,
    },
    /// Read a plan file and verify it on `setup`'s plane.
    Open {
        /// The plane's inputs.
        setup: Setup,
        /// The plan file's text.
        text: String,
    },
}

/// Fraction of robots on target and minimum clearance over the motion.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Curves {
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Fraction of working robots within the arrival tolerance of their
    /// targets, per sample.
    pub on_target: Vec<f64>,
    /// Smallest clearance between arms, or arm and fiducial (mm), per
    /// sample; `None` where nothing can touch.
    pub clearance_mm: Vec<Option<f64>>,
}

/// A plan and what the page shows of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Planned {
    /// The plan file (inputs, trajectory, outcome, verification).
    pub document: PlanDocument,
    /// Robot ids with their targets' fibre positions (mm), plane order.
    pub target_xy: Vec<(f64, f64)>,
    /// The completeness condition per neighbourhood after the rounds.
    pub verdicts: Vec<NeighbourhoodVerdict>,
    /// Modification rounds per neighbourhood.
    pub rounds: Vec<usize>,
    /// Over time.
    pub curves: Curves,
    /// Targets assigned of targets offered.
    pub assigned: usize,
    /// Time the assignment took here (ms).
    pub assignment_ms: f64,
    /// Time planning and verification took here (ms).
    pub planning_ms: f64,
    /// Revisions of the assignment where a plan left robots short (empty
    /// when the first plan was complete).
    #[serde(default)]
    pub revisions: Vec<csa_core::Revision>,
}

/// One case of the explore view (a coordination, maybe a swept value).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// `direct` or `two-phase`.
    pub coordination: String,
    /// The swept parameter's value, if any.
    pub value: Option<f64>,
    /// Scenarios planned.
    pub scenarios: u32,
    /// Complete (every robot on target, verified).
    pub complete: u32,
    /// Complete by the field alone.
    pub field_alone: u32,
    /// Modification rounds per scenario.
    pub rounds: Vec<usize>,
    /// Coordination time per complete scenario (s).
    pub times_s: Vec<f64>,
}

/// What the worker answers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Reply {
    /// The worker is listening (messages sent before are lost: the page
    /// holds its requests until this).
    Ready,
    /// Still working.
    Progress {
        /// Units done.
        done: u32,
        /// Units in all.
        total: u32,
        /// What it is doing.
        stage: String,
    },
    /// A plan.
    Planned {
        /// It.
        planned: Box<Planned>,
    },
    /// An explore run.
    Explored {
        /// Per case.
        cases: Vec<Case>,
    },
    /// A plan file, read and verified.
    Opened {
        /// It, with its curves.
        planned: Box<Planned>,
    },
    /// Something was wrong with the inputs.
    Error {
        /// What, in words.
        message: String,
    },
}
