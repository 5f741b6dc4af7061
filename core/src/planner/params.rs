//! What a plan is asked with: the field's parameters (the paper's Table
//! 1 and the integration's own), direct or two-phase coordination, and
//! why a plan could not be made.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The field's default collision-avoidance envelope D between second-arm
/// segments (mm); the assignment's default fibre spacing
/// ([`crate::assignment::DEFAULT_ENVELOPE_MM`]) follows it.
pub const DEFAULT_FIELD_ENVELOPE_MM: f64 = 7.0;

/// The CAPF's parameters (the paper's lambda_1..3, D and d, its Table 1
/// steps), with the integration's own.
// Defaults for missing keys, so a parameter file names only what it
// changes; unknown keys are an error, so a typo is not silently ignored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CapfParams {
    /// Attractive weight lambda_1.
    pub l1: f64,
    /// Repulsive weight lambda_2.
    pub l2: f64,
    /// Cooperative attractive weight lambda_3.
    pub l3: f64,
    /// Collision-avoidance envelope D between second-arm segments (mm).
    pub envelope_mm: f64,
    /// Safety radius d between second-arm segments (mm): twice the buffer
    /// means touching capsules.
    pub safety_mm: f64,
    /// Gain from the field to joint speed (1/s).
    pub gain: f64,
    /// Output time step (s), the paper's 0.25.
    pub time_step_s: f64,
    /// Integration sub-steps per time step.
    pub sub_steps: u32,
    /// A robot holds still rather than come closer than this (mm).
    pub hold_margin_mm: f64,
    /// A robot has arrived within this of its target angles (deg); the
    /// paper's rotational step is 0.1.
    pub arrival_tolerance_deg: f64,
    /// The longest coordination simulated (s).
    pub max_time_s: f64,
    /// The completeness condition holds for a neighbourhood when its
    /// linearised equilibrium lies within this of the targets (mm).
    pub completeness_tolerance_mm: f64,
    /// The field hands over to the fallback when no robot has come a degree
    /// closer to its target for this long (s).
    pub deadlock_s: f64,
    /// Whether the fallback brings in the robots the field leaves short;
    /// without it the plan is the field's alone (still verified), to see
    /// what the paper's method does by itself.
    pub fallback: bool,
    /// When the robots the field leaves short and every robot that can
    /// touch them are at least half of the working robots (and fit in one
    /// fallback cluster), whether the fallback starts from the start
    /// configuration (the field's motion dropped: the fallback would fold
    /// most of it away again) rather than from where the field stopped.
    /// Either way the other is tried if the first leaves a robot short.
    pub fallback_from_start: bool,
    /// Whether, once every robot has a path, each may leave it and go
    /// straight to its target at full speed where that keeps the margin to
    /// everything moving around it, and the last to arrive may take a
    /// faster path through joint space and time around the others' (beyond
    /// the paper: it shortens the fallback's folds and the field's
    /// detours; off, the plan is the field's and the fallback's as they
    /// made it). Only with the fallback: without it the plan is the
    /// field's alone.
    pub straight_finish: bool,
    /// On planes of at least this many working robots, a plan that the
    /// shortening leaves later than 1.3 times its kinematic lower bound
    /// (or with a robot short) is shortened a second time, on a lattice
    /// twice as fine, and the sooner of the two kept (beyond the paper;
    /// where it runs it can take most of the planning: on `hex:1000`
    /// seeds 0 and 1, 23.8 s against 6.0 s and 29.6 s against 11.9 s,
    /// `docs/algorithm.md`). 0 for every plane.
    pub fine_shortening_from: usize,
}

impl Default for CapfParams {
    fn default() -> Self {
        Self {
            l1: 1.0,
            l2: 3.0,
            l3: 0.1,
            envelope_mm: DEFAULT_FIELD_ENVELOPE_MM,
            safety_mm: 4.0,
            gain: 4.0,
            time_step_s: 0.25,
            sub_steps: 10,
            hold_margin_mm: crate::collision::REST_CLEARANCE_MM,
            arrival_tolerance_deg: 0.01,
            max_time_s: 40.0,
            deadlock_s: 4.0,
            completeness_tolerance_mm: 0.01,
            fallback: true,
            fallback_from_start: true,
            straight_finish: true,
            fine_shortening_from: 900,
        }
    }
}

/// Direct or two-phase coordination (section 3.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Coordination {
    /// Straight from the start configuration to the targets.
    #[default]
    Direct,
    /// Every robot folds first (alpha 0, beta 180), then goes to its target.
    TwoPhase,
}

/// Why a plan could not be made.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum PlanError {
    /// A parameter is unusable.
    #[error("bad parameter: {0}")]
    Parameter(String),
    /// Start or target angles do not have one entry per robot.
    #[error("{what} has {found} robots, the plane {expected}")]
    Length {
        /// Which input.
        what: String,
        /// Robots on the plane.
        expected: usize,
        /// Entries given.
        found: usize,
    },
    /// An angle is not finite or outside its joint range.
    #[error(
        "robot {robot}: {what} angles alpha {alpha} beta {beta} deg are not finite or outside the joint ranges"
    )]
    Angles {
        /// Positioner id.
        robot: u32,
        /// `start` or `target`.
        what: String,
        /// Alpha (deg).
        alpha: f64,
        /// Beta (deg).
        beta: f64,
    },
    /// The start or target configuration collides.
    #[error("the {what} configuration collides: {contact}")]
    Collides {
        /// `start` or `target`.
        what: String,
        /// Where.
        contact: String,
    },
}

impl CapfParams {
    /// Why the parameters cannot be used, if they cannot.
    pub fn validate(&self) -> Result<(), PlanError> {
        let positive = [
            ("l1", self.l1),
            ("envelope_mm", self.envelope_mm),
            ("safety_mm", self.safety_mm),
            ("gain", self.gain),
            ("time_step_s", self.time_step_s),
            ("max_time_s", self.max_time_s),
            ("deadlock_s", self.deadlock_s),
            ("completeness_tolerance_mm", self.completeness_tolerance_mm),
            ("arrival_tolerance_deg", self.arrival_tolerance_deg),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlanError::Parameter(format!(
                    "{name} must be a positive number, got {v}"
                )));
            }
        }
        for (name, v) in [
            ("l2", self.l2),
            ("l3", self.l3),
            ("hold_margin_mm", self.hold_margin_mm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PlanError::Parameter(format!(
                    "{name} must be zero or more, got {v}"
                )));
            }
        }
        if self.safety_mm >= self.envelope_mm {
            return Err(PlanError::Parameter(format!(
                "the safety radius d = {} mm must be smaller than the envelope D = {} mm",
                self.safety_mm, self.envelope_mm
            )));
        }
        if self.sub_steps == 0 {
            return Err(PlanError::Parameter("sub_steps must be at least 1".into()));
        }
        Ok(())
    }
}
