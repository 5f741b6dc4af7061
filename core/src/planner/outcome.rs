//! What a plan achieves: per robot (arrived, when, oscillations, path
//! length) and overall (complete, coordination time against the
//! kinematic lower bound, clearance, modification rounds, fallback).

use serde::{Deserialize, Serialize};

use crate::trajectory::Trajectory;
use crate::verify::VerifyReport;

/// One robot's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotOutcome {
    /// Positioner id.
    pub robot: u32,
    /// Whether it reached its target.
    pub arrived: bool,
    /// When (s).
    pub arrival_s: f64,
    /// Joint-velocity reversals.
    pub oscillations: usize,
    /// Joint travel, both joints (deg).
    pub path_deg: f64,
    /// Whether the field alone brought it in (before any fallback; also
    /// when the fallback then planned from the start and dropped the
    /// field's motion, see [`Outcome::fallback_from_start`]).
    pub by_field: bool,
    /// Why it did not arrive, when it did not.
    pub reason: Option<String>,
}

/// The whole plan's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Every robot arrived.
    pub complete: bool,
    /// Robots that arrived (disabled ones count as arrived where they stand).
    pub arrived: usize,
    /// When the last robot arrived (s).
    pub coordination_time_s: f64,
    /// The kinematic lower bound: the longest single-robot move at full
    /// speed (s).
    pub lower_bound_s: f64,
    /// Coordination time over the lower bound (1 when nothing moves).
    pub time_ratio: f64,
    /// The smallest clearance between arms (and fiducials) over the whole
    /// motion, from the verification (mm; infinite, `null` in JSON, when
    /// nothing can touch).
    #[serde(with = "crate::verify::unbounded_mm")]
    pub min_clearance_mm: f64,
    /// The most modification rounds any neighbourhood needed (0 to 5).
    pub modification_rounds: usize,
    /// Whether the completeness condition held for every neighbourhood
    /// after the rounds: the prediction that the field alone completes.
    pub condition_complete: bool,
    /// Waves of the fallback that finished the coordination (0: the field
    /// alone brought every robot in).
    pub fallback_waves: usize,
    /// Whether the fallback planned from the start configuration, the
    /// field's motion dropped (`CapfParams::fallback_from_start`), rather
    /// than from where the field stopped.
    #[serde(default)]
    pub fallback_from_start: bool,
    /// Per robot.
    pub robots: Vec<RobotOutcome>,
}

/// A plan: the trajectory, what it achieves, and its verification.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Every robot's path (robots that do not move have one point).
    pub trajectory: Trajectory,
    /// What it achieves.
    pub outcome: Outcome,
    /// The independent verification.
    pub verification: VerifyReport,
}
