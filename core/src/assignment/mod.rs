//! Target assignment (the paper's section 3.3 and its 2020 optimal-assignment
//! paper): which robot takes which target.
//!
//! Every strategy works on the same sparse robot-target graph from
//! [`crate::reachability`] and ends with the same conflict repair, so their
//! results compare directly:
//!
//! - [`Strategy::Optimal`]: at most one target per robot and one robot per
//!   target, maximising the number of assigned targets, then their total
//!   priority, then minimising the total coordination effort, solved exactly
//!   ([`matching`]).
//! - [`Strategy::Nearest`]: the paper's "minimum coordination", greedily the
//!   cheapest robot-target pairs first.
//! - [`Strategy::MaxDistribution`]: the paper's heuristic of spreading the
//!   assigned robots apart, each robot in turn taking the free target farthest
//!   from its neighbours' fibres.
//!
//! **Coordination effort** of a robot is the time (s) it needs to go from its
//! start angles to its final angles with both joints moving at once at their
//! maximum speeds: `max(|d alpha| / alpha_speed, |d beta| / beta_speed)`.
//! Joints do not wrap: the ranges end at hard stops. Robots left without a
//! target park (folded, or staying where they are, by option) and their
//! parking effort counts too, so the total is the whole plane's effort.
//!
//! **Repair**: the matching knows nothing of arms. Afterwards every pair of
//! robots that can touch is checked at the final configuration (capsules),
//! and adjacent assigned robots must keep their fibres at least the
//! planner's envelope apart. A conflict is repaired by the cheapest of:
//! flipping one robot's elbow branch, keeping a parked robot where it is
//! instead of folding it, or taking the less valuable target (lower
//! priority, then higher effort) from its robot; parked robots then take
//! free targets they can reach without conflict. When a round had to give
//! targets up, every robot-target pair that took part in a conflict gets a
//! penalty of [`CONFLICT_PENALTY_S`] added to its cost and the matching runs
//! again; the count term keeps the number of targets at its maximum, so the
//! penalties only steer the matching to other full matchings. This repeats
//! until a round needs no give-up (at most [`AssignmentOptions::max_rounds`] rounds, and no more than
//! [`AssignmentOptions::patience_rounds`] in a row without a better outcome).
//! The best round is kept (most targets, then priority, then least
//! effort), and each target its repair gave up, and no robot has in the end,
//! is reported with its conflict.

pub mod matching;

mod heuristics;
mod repair;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::focal_plane::{Configuration, ConfigurationProblem, FocalPlane};
use crate::kinematics::Pose;
use crate::reachability::{Reach, ReachOptions, Reachability};
use crate::robot::JointAngles;
use crate::targets::Target;

pub use self::repair::{Conflict, GivenUp};

/// Default smallest distance between adjacent assigned fibres (mm): the
/// field's envelope `D` (`CapfParams::envelope_mm`, 7 mm by default). Adjacent targets
/// closer than `D` feel each other's repulsion at their targets, so the
/// completeness condition fails for their neighbourhood by construction
/// (the field's fade near the target still lets them arrive). Keeping them
/// `D` apart costs about 0.2 % of the bench's targets and 0.04 % at 500
/// robots, and makes the condition hold with no modification round in 988
/// of 1000 bench scenarios against 348 at 5 mm (`docs/algorithm.md`, the
/// completeness condition). The default was 5 mm until 2026-12-17.
pub const DEFAULT_ENVELOPE_MM: f64 = crate::planner::DEFAULT_FIELD_ENVELOPE_MM;

/// The default most matching-and-repair rounds of an assignment.
pub const DEFAULT_MAX_ROUNDS: usize = 4;

/// The default number of rounds in a row without a better outcome after
/// which the rounds stop.
pub const DEFAULT_PATIENCE_ROUNDS: usize = 2;

/// What one conflict adds to a robot-target pair's cost in later rounds (s).
pub const CONFLICT_PENALTY_S: f64 = 5.0;

/// How to pick targets for robots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Exact: most targets, then most priority, then least effort.
    #[default]
    Optimal,
    /// Greedy cheapest pairs first (the paper's minimum coordination).
    Nearest,
    /// Greedy spreading (the paper's maximum distribution).
    MaxDistribution,
}

impl Strategy {
    /// All strategies, for comparisons.
    pub const ALL: [Strategy; 3] = [
        Strategy::Optimal,
        Strategy::Nearest,
        Strategy::MaxDistribution,
    ];

    /// The name used on command lines and in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Strategy::Optimal => "optimal",
            Strategy::Nearest => "nearest",
            Strategy::MaxDistribution => "max-distribution",
        }
    }

    /// Parses [`Strategy::as_str`].
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }
}

/// Where robots without a target go.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Park {
    /// Fold (alpha 0, beta 180 degrees).
    #[default]
    Fold,
    /// Stay at the start angles.
    Stay,
}

/// Options of an assignment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssignmentOptions {
    /// The strategy.
    pub strategy: Strategy,
    /// Where robots without a target go.
    pub park: Park,
    /// Smallest distance between the fibres of adjacent assigned robots (mm);
    /// 0 turns the rule off.
    pub envelope_mm: f64,
    /// Reachability options (the disabled-robot side constraint).
    pub reach: ReachOptions,
    /// The most matching-and-repair rounds (at least 1): more rounds can win
    /// back targets lost to conflicts, each costs one matching.
    pub max_rounds: usize,
    /// Rounds in a row without a better outcome after which the rounds stop.
    pub patience_rounds: usize,
}

impl Default for AssignmentOptions {
    fn default() -> Self {
        Self {
            strategy: Strategy::Optimal,
            park: Park::Fold,
            envelope_mm: DEFAULT_ENVELOPE_MM,
            reach: ReachOptions::default(),
            max_rounds: DEFAULT_MAX_ROUNDS,
            patience_rounds: DEFAULT_PATIENCE_ROUNDS,
        }
    }
}

/// Why an assignment could not be made.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum AssignmentError {
    /// The start configuration does not have one entry per robot.
    #[error("the start configuration has {found} robots, the plane {expected}")]
    ConfigurationLength {
        /// Robots on the plane.
        expected: usize,
        /// Entries in the configuration.
        found: usize,
    },
    /// A start angle is NaN, infinite or outside its joint range.
    #[error(
        "robot {robot}: start angles alpha {alpha} beta {beta} deg are not finite or outside the joint ranges"
    )]
    BadStart {
        /// Positioner id.
        robot: u32,
        /// Its alpha (degrees).
        alpha: f64,
        /// Its beta (degrees).
        beta: f64,
    },
    /// Two robots (or a robot and a fiducial) collide at the start.
    #[error("the start configuration collides: {0}")]
    StartCollides(String),
    /// A target has a NaN or infinite coordinate or priority, or a negative priority.
    #[error("target {id}: position and priority must be finite, priority zero or more")]
    BadTarget {
        /// The target's id.
        id: u64,
    },
    /// The envelope is negative or not a number.
    #[error("envelope_mm must be zero or more, got {0}")]
    BadEnvelope(f64),
}

/// A robot's part in an assignment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotAssignment {
    /// The target's index in the targets given, `None` when parked.
    pub target: Option<usize>,
    /// The robot's final angles (degrees).
    pub angles: JointAngles,
    /// Its coordination effort (s).
    pub effort_s: f64,
}

/// The result of an assignment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// The strategy used.
    pub strategy: Strategy,
    /// One entry per robot of the plane, in plane order.
    pub robots: Vec<RobotAssignment>,
    /// Targets assigned.
    pub assigned: usize,
    /// Their total priority.
    pub total_priority: f64,
    /// The total coordination effort of every robot, parking included (s).
    pub total_effort_s: f64,
    /// Targets the repair gave up, with the conflict behind each.
    pub given_up: Vec<GivenUp>,
    /// Targets no working robot can reach (indices).
    pub unreachable: Vec<usize>,
    /// Unreachable targets inside a disabled robot's patrol zone (indices).
    pub orphans: Vec<usize>,
    /// Connected components of the robot-target graph.
    pub components: usize,
    /// Robots in the largest component.
    pub largest_component: usize,
    /// Matching-and-repair rounds run (1 when the first matching had no
    /// conflict).
    pub repair_rounds: usize,
}

impl Assignment {
    /// The final configuration: every robot's angles.
    pub fn final_configuration(&self) -> Configuration {
        Configuration {
            angles: self.robots.iter().map(|r| r.angles).collect(),
        }
    }
}

/// One robot's ways to take one target: its reaches (one per branch), the
/// cheapest first.
#[derive(Clone, Debug)]
pub(crate) struct Candidate {
    pub target: usize,
    pub reaches: Vec<Reach>,
    /// The robot's pose for each reach.
    pub poses: Vec<Pose>,
    pub effort_s: f64,
    /// Added to the effort in the strategies' costs (s): this pair took
    /// part in conflicts in earlier rounds.
    pub penalty_s: f64,
}

/// Everything the strategies and the repair share.
pub(crate) struct Problem<'a> {
    pub plane: &'a FocalPlane,
    pub start: &'a Configuration,
    pub targets: &'a [Target],
    pub options: &'a AssignmentOptions,
    /// Each robot's candidates, by target index.
    pub candidates: Vec<Vec<Candidate>>,
    /// Each robot's angles when it has no target.
    pub park: Vec<JointAngles>,
}

/// Assigns `targets` to the robots of `plane` starting at `start`.
pub fn assign(
    plane: &FocalPlane,
    start: &Configuration,
    targets: &[Target],
    options: &AssignmentOptions,
) -> Result<Assignment, AssignmentError> {
    assign_avoiding(plane, start, targets, options, &[])
}

/// [`assign`], never giving robot `i` target `t` for a pair `(i, t)` of
/// `avoid` (plane and target indices): the revision of an assignment whose
/// plan could not bring those robots to those targets.
pub fn assign_avoiding(
    plane: &FocalPlane,
    start: &Configuration,
    targets: &[Target],
    options: &AssignmentOptions,
    avoid: &[(usize, usize)],
) -> Result<Assignment, AssignmentError> {
    validate(plane, start, targets, options)?;
    let reach = Reachability::compute(plane, start, targets, &options.reach);
    let mut problem = Problem::new(plane, start, targets, options, &reach);
    for &(i, t) in avoid {
        if let Some(c) = problem.candidates.get_mut(i) {
            c.retain(|c| c.target != t);
        }
    }
    // Rounds: match, repair, and make every robot-target pair that took part
    // in a conflict dearer, so that the next matching prefers other ways to
    // keep the same count. The count term stays dominant, so a penalty never
    // costs a target by itself; the cap bounds the time.
    let mut rounds = 0;
    let mut best = None;
    let mut stale = 0;
    let (outcome, components, largest_component) = loop {
        rounds += 1;
        let (choice, components, largest) = match options.strategy {
            Strategy::Optimal => heuristics::optimal(&problem),
            Strategy::Nearest => (heuristics::nearest(&problem), 0, 0),
            Strategy::MaxDistribution => (heuristics::max_distribution(&problem), 0, 0),
        };
        let outcome = repair::repair(&problem, choice);
        let struck = outcome.struck.clone();
        // Keep the best round: most targets, then priority, then least effort.
        let (value, before) = (
            outcome.value(targets),
            best.as_ref()
                .map(|(b, _, _): &(repair::Outcome, usize, usize)| b.value(targets)),
        );
        // Patience counts rounds that won no target or priority; a round that
        // only saves effort is kept but does not buy more rounds.
        match before {
            Some(b) if (value.0, value.1) <= (b.0, b.1) => stale += 1,
            _ => stale = 0,
        }
        let lost = outcome.lost;
        if before.is_none_or(|b| value > b) {
            best = Some((outcome, components, largest));
        }
        if lost == 0 || rounds >= options.max_rounds || stale >= options.patience_rounds {
            break best.expect("one round ran");
        }
        for &(i, t) in &struck {
            for c in problem.candidates[i].iter_mut().filter(|c| c.target == t) {
                c.penalty_s += CONFLICT_PENALTY_S;
            }
        }
    };
    let robots = outcome.robots;
    let mut has_robot = vec![false; targets.len()];
    for t in robots.iter().filter_map(|r| r.target) {
        has_robot[t] = true;
    }
    // Every target the matching had and no robot has in the end, with the
    // conflict that took it, or as displaced by the moves around one.
    let given_up: Vec<GivenUp> = outcome
        .matched
        .iter()
        .filter(|&&(_, t)| !has_robot[t])
        .map(|&(i, t)| {
            outcome
                .given_up
                .iter()
                .find(|g| g.target == t)
                .copied()
                .unwrap_or(GivenUp {
                    target: t,
                    target_id: targets[t].id,
                    robot: plane.robots[i].id,
                    conflict: Conflict::Displaced,
                })
        })
        .collect();
    let assigned = robots.iter().filter(|r| r.target.is_some()).count();
    Ok(Assignment {
        strategy: options.strategy,
        assigned,
        total_priority: robots
            .iter()
            .filter_map(|r| r.target)
            .map(|t| targets[t].priority)
            .sum(),
        total_effort_s: robots.iter().map(|r| r.effort_s).sum(),
        robots,
        given_up,
        unreachable: reach.unreachable().collect(),
        orphans: reach.orphans,
        components,
        largest_component,
        repair_rounds: rounds,
    })
}

fn validate(
    plane: &FocalPlane,
    start: &Configuration,
    targets: &[Target],
    options: &AssignmentOptions,
) -> Result<(), AssignmentError> {
    plane
        .check_configuration(start)
        .map_err(|problem| match problem {
            ConfigurationProblem::Length { expected, found } => {
                AssignmentError::ConfigurationLength { expected, found }
            }
            ConfigurationProblem::Angles { robot, alpha, beta } => {
                AssignmentError::BadStart { robot, alpha, beta }
            }
            ConfigurationProblem::Collides(contact) => AssignmentError::StartCollides(contact),
        })?;
    if let Some(t) = targets
        .iter()
        .find(|t| !(t.pos.is_finite() && t.priority.is_finite() && t.priority >= 0.0))
    {
        return Err(AssignmentError::BadTarget { id: t.id });
    }
    if !(options.envelope_mm.is_finite() && options.envelope_mm >= 0.0) {
        return Err(AssignmentError::BadEnvelope(options.envelope_mm));
    }
    Ok(())
}

impl<'a> Problem<'a> {
    fn new(
        plane: &'a FocalPlane,
        start: &'a Configuration,
        targets: &'a [Target],
        options: &'a AssignmentOptions,
        reach: &Reachability,
    ) -> Self {
        let g = &plane.geometry;
        let mut candidates: Vec<Vec<Candidate>> = vec![Vec::new(); plane.len()];
        for (t, reaches) in reach.per_target.iter().enumerate() {
            // Reaches come sorted by robot: group each robot's branches.
            for group in reaches.chunk_by(|a, b| a.robot == b.robot) {
                let i = group[0].robot;
                let mut reaches = group.to_vec();
                let cost = |r: &Reach| g.move_time_s(start.angles[i], r.angles);
                reaches.sort_by(|a, b| cost(a).total_cmp(&cost(b)));
                candidates[i].push(Candidate {
                    target: t,
                    effort_s: cost(&reaches[0]),
                    poses: reaches.iter().map(|r| plane.pose(i, r.angles)).collect(),
                    reaches,
                    penalty_s: 0.0,
                });
            }
        }
        let park = plane
            .robots
            .iter()
            .zip(&start.angles)
            .map(|(robot, &a)| match options.park {
                Park::Fold if robot.enabled => JointAngles::FOLDED,
                _ => a,
            })
            .collect();
        Self {
            plane,
            start,
            targets,
            options,
            candidates,
            park,
        }
    }

    /// The effort (s) of parking robot `i`.
    pub fn park_effort(&self, i: usize) -> f64 {
        self.plane
            .geometry
            .move_time_s(self.start.angles[i], self.park[i])
    }
}
