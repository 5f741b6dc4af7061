//! The CSA loop's last resort: where the coordination cannot bring every
//! robot to its target, the paper's strategy (section 2, its Fig. 2) has
//! the "assignment to targets ... revised". The robot-target pairs the
//! plan left short are struck from the matching, the targets assigned
//! again (another robot may take a struck target, the robot another
//! target) and the coordination planned again; the better plan is kept.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::assignment::{Assignment, AssignmentError, AssignmentOptions, assign, assign_avoiding};
use crate::focal_plane::{Configuration, FocalPlane};
use crate::targets::Target;

use super::{CapfParams, Coordination, Plan, PlanError, Progress, plan_observed};

/// The most revisions of one assignment: each costs a whole plan.
pub const MAX_REVISIONS: usize = 2;

/// One revision of the assignment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Revision {
    /// The (positioner id, target id) pairs struck, all revisions so far.
    pub struck: Vec<(u32, u64)>,
    /// Targets assigned by the revised assignment.
    pub assigned: usize,
    /// Targets its plan brings a fibre to.
    pub observed: usize,
    /// Whether its plan is complete.
    pub complete: bool,
}

/// An assignment and its plan, after the revisions it needed.
#[derive(Clone, Debug, PartialEq)]
pub struct Revised {
    /// The assignment planned.
    pub assignment: Assignment,
    /// Its plan.
    pub plan: Plan,
    /// Every revision tried, in order (empty when the first plan was
    /// complete); the kept one is the last that observes most targets.
    pub revisions: Vec<Revision>,
}

/// Why no assignment or plan could be made.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RevisionError {
    /// The assignment failed.
    #[error(transparent)]
    Assignment(#[from] AssignmentError),
    /// The planner failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// Targets the plan brings a fibre to: robots with a target that arrive.
pub fn observed(assignment: &Assignment, plan: &Plan) -> usize {
    assignment
        .robots
        .iter()
        .zip(&plan.outcome.robots)
        .filter(|(a, o)| a.target.is_some() && o.arrived)
        .count()
}

/// Assigns `targets` and plans the coordination from `start`, then
/// [`Job::revise`]s the assignment up to [`MAX_REVISIONS`] times.
pub fn assign_and_plan(
    plane: &FocalPlane,
    start: &Configuration,
    targets: &[Target],
    options: &AssignmentOptions,
    coordination: Coordination,
    params: &CapfParams,
) -> Result<Revised, RevisionError> {
    let a = assign(plane, start, targets, options)?;
    let job = Job {
        plane,
        start,
        targets,
        options,
        coordination,
        params,
        observe: &super::progress::unobserved,
    };
    job.plan(a, MAX_REVISIONS)
}

/// What is assigned and planned, for [`Job::revise`].
#[derive(Clone, Copy)]
pub struct Job<'a> {
    /// The plane.
    pub plane: &'a FocalPlane,
    /// The start configuration.
    pub start: &'a Configuration,
    /// The targets.
    pub targets: &'a [Target],
    /// How they are assigned.
    pub options: &'a AssignmentOptions,
    /// Direct or two-phase.
    pub coordination: Coordination,
    /// The field's parameters.
    pub params: &'a CapfParams,
    /// Told each stage of each plan as it starts, and each revision
    /// ([`Progress`]); it only watches.
    pub observe: &'a dyn Fn(Progress),
}

impl Job<'_> {
    /// Plans `assignment`, then [`Job::revise`]s it up to `max_revisions`
    /// times.
    pub fn plan(
        &self,
        assignment: Assignment,
        max_revisions: usize,
    ) -> Result<Revised, RevisionError> {
        let first = self.plan_of(&assignment)?;
        self.revise(assignment, first, max_revisions)
    }

    /// Revises `assignment` (planned as `plan`) up to `max_revisions` times
    /// while the plan leaves a robot short of its target: the pairs left
    /// short (of every revision so far) are struck and the targets assigned
    /// and planned again. A revised plan is kept only if it is complete and
    /// observes no fewer targets, or, incomplete, observes more.
    pub fn revise(
        &self,
        assignment: Assignment,
        plan: Plan,
        max_revisions: usize,
    ) -> Result<Revised, RevisionError> {
        let mut short = short_pairs(&assignment, &plan);
        let mut complete = plan.outcome.complete;
        let (mut assignment, mut best) = (assignment, plan);
        let mut revisions = Vec::new();
        let mut avoid: Vec<(usize, usize)> = Vec::new();
        while !complete && revisions.len() < max_revisions {
            let before = avoid.len();
            for pair in short {
                if !avoid.contains(&pair) {
                    avoid.push(pair);
                }
            }
            if avoid.len() == before {
                break;
            }
            (self.observe)(Progress::Revision {
                n: revisions.len() + 1,
            });
            let a = assign_avoiding(self.plane, self.start, self.targets, self.options, &avoid)?;
            let p = self.plan_of(&a)?;
            let seen = observed(&a, &p);
            complete = p.outcome.complete;
            revisions.push(Revision {
                struck: avoid
                    .iter()
                    .map(|&(i, t)| (self.plane.robots[i].id, self.targets[t].id))
                    .collect(),
                assigned: a.assigned,
                observed: seen,
                complete,
            });
            short = short_pairs(&a, &p);
            let kept = observed(&assignment, &best);
            let better = if complete {
                !best.outcome.complete || seen >= kept
            } else {
                !best.outcome.complete && seen > kept
            };
            if better {
                (assignment, best) = (a, p);
            }
        }
        Ok(Revised {
            assignment,
            plan: best,
            revisions,
        })
    }

    /// The plan of `assignment`.
    fn plan_of(&self, assignment: &Assignment) -> Result<Plan, PlanError> {
        let goal = assignment.final_configuration();
        plan_observed(
            self.plane,
            self.start,
            &goal,
            self.coordination,
            self.params,
            self.observe,
        )
    }
}

/// The (robot, target) index pairs `plan` leaves short.
fn short_pairs(assignment: &Assignment, plan: &Plan) -> Vec<(usize, usize)> {
    plan.outcome
        .robots
        .iter()
        .zip(&assignment.robots)
        .enumerate()
        .filter_map(|(i, (o, r))| r.target.filter(|_| !o.arrived).map(|t| (i, t)))
        .collect()
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use crate::{Scenario, ScenarioSpec};

    #[test]
    fn a_revision_strikes_the_pairs_left_short_and_keeps_the_better_plan() {
        // The field alone (no fallback) leaves robots short of their
        // targets on bench seed 1: something to revise.
        let plane = FocalPlane::bench19();
        let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, 1)).unwrap();
        let options = AssignmentOptions::default();
        let params = CapfParams {
            fallback: false,
            ..CapfParams::default()
        };
        let told = std::cell::RefCell::new(Vec::new());
        let job = Job {
            plane: &plane,
            start: &s.start,
            targets: &s.targets,
            options: &options,
            coordination: Coordination::Direct,
            params: &params,
            observe: &|p| told.borrow_mut().push(p),
        };
        let a = assign_avoiding(&plane, &s.start, &s.targets, &options, &[]).unwrap();
        let p = super::super::plan(
            &plane,
            &s.start,
            &a.final_configuration(),
            job.coordination,
            &params,
        )
        .unwrap();
        assert!(!p.outcome.complete);
        let first = observed(&a, &p);
        let short: Vec<(u32, u64)> = p
            .outcome
            .robots
            .iter()
            .zip(&a.robots)
            .filter(|(o, r)| !o.arrived && r.target.is_some())
            .map(|(o, r)| (o.robot, s.targets[r.target.unwrap()].id))
            .collect();
        let first_assignment = a.clone();
        let revised = job.revise(a, p, 2).unwrap();
        assert!(!revised.revisions.is_empty());
        // Each revision is told before its plan's stages (the field alone:
        // no fallback, no shortening).
        let stages = [Progress::Condition, Progress::Field, Progress::Verification];
        let expected: Vec<Progress> = (1..=revised.revisions.len())
            .flat_map(|n| std::iter::once(Progress::Revision { n }).chain(stages))
            .collect();
        assert_eq!(told.into_inner(), expected);
        // The first revision strikes exactly the pairs left short; each
        // strikes what the ones before did, and more.
        assert_eq!(revised.revisions[0].struck, short);
        for w in revised.revisions.windows(2) {
            assert!(w[1].struck.len() > w[0].struck.len());
            assert!(w[1].struck.starts_with(&w[0].struck));
        }
        // What is kept observes no fewer targets and verifies; a revised
        // assignment gives no robot a target struck for it.
        assert!(observed(&revised.assignment, &revised.plan) >= first);
        assert!(revised.plan.verification.ok);
        let gives = |a: &Assignment, pairs: &[(u32, u64)]| {
            a.robots.iter().enumerate().any(|(k, r)| {
                r.target
                    .is_some_and(|t| pairs.contains(&(plane.robots[k].id, s.targets[t].id)))
            })
        };
        assert!(gives(&first_assignment, &short));
        if revised.assignment != first_assignment {
            assert!(!gives(&revised.assignment, &short));
        }
        let all: Vec<(usize, usize)> = first_assignment
            .robots
            .iter()
            .enumerate()
            .filter_map(|(k, r)| r.target.map(|t| (k, t)))
            .take(5)
            .collect();
        let avoiding = assign_avoiding(&plane, &s.start, &s.targets, &options, &all).unwrap();
        for (k, t) in all {
            assert_ne!(avoiding.robots[k].target, Some(t));
        }
    }
}
