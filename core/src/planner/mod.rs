//! The planner: the completeness seeker algorithm. For every robot, from
//! its start angles to its assigned target angles:
//!
//! 1. the completeness condition per neighbourhood on the targets, with the
//!    paper's modification rounds where it fails ([`completeness::seek`]);
//! 2. coordination by cooperative artificial potential fields (`capf`),
//!    directly or in two phases (the paper's section 3.2), with the
//!    per-robot weights from step 1 and a safety hold;
//! 3. beyond the paper, a fallback (`fallback`) for the robots the field
//!    leaves short: their cluster folds and redeploys along searched paths;
//! 4. beyond the paper, straight finishes (`shortcut`): each robot cuts its
//!    waits and goes straight to its target where that stays clear of
//!    everything moving around it;
//! 5. the independent safety verification of the whole trajectory: a plan
//!    is reported complete only if every robot arrived and it verifies.
//!
//! Where a plan leaves robots short, [`revision`] revises the assignment
//! (the paper's last resort) and plans again.
//!
//! Where it stands against the paper is in `docs/results.md`; the field,
//! the condition and every departure from the paper in `docs/algorithm.md`.

mod capf;
pub mod completeness;
pub mod document;
mod fallback;
mod outcome;
mod params;
mod progress;
pub mod revision;
mod sampling;
mod shortcut;

pub use document::{DocumentError, PlanDocument};
pub use outcome::{Outcome, Plan, RobotOutcome};
pub use params::{CapfParams, Coordination, DEFAULT_FIELD_ENVELOPE_MM, PlanError};
pub use progress::Progress;
pub use revision::{Job, Revised, Revision, RevisionError, assign_and_plan};

use crate::focal_plane::{Configuration, ConfigurationProblem, FocalPlane};
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory, Trajectory};
use crate::verify::{VerifyOptions, verify};

/// Plans the coordination of `plane` from `start` to `targets` (both in
/// plane order; disabled robots must keep their start angles as target).
pub fn plan(
    plane: &FocalPlane,
    start: &Configuration,
    targets: &Configuration,
    coordination: Coordination,
    params: &CapfParams,
) -> Result<Plan, PlanError> {
    plan_observed(
        plane,
        start,
        targets,
        coordination,
        params,
        &progress::unobserved,
    )
}

/// [`plan`], telling `observe` each stage as it starts ([`Progress`]):
/// the same plan.
pub fn plan_observed(
    plane: &FocalPlane,
    start: &Configuration,
    targets: &Configuration,
    coordination: Coordination,
    params: &CapfParams,
    observe: &dyn Fn(Progress),
) -> Result<Plan, PlanError> {
    params.validate()?;
    check_configuration(plane, start, "start")?;
    check_configuration(plane, targets, "target")?;
    let mut targets = targets.angles.clone();
    for (i, r) in plane.robots.iter().enumerate() {
        if !r.enabled {
            targets[i] = start.angles[i];
        }
    }
    // The CSA: the completeness condition per neighbourhood on the targets,
    // modification rounds where it fails, then the coordination.
    let fibres: Vec<_> = (0..plane.len())
        .map(|i| plane.pose(i, targets[i]).fibre)
        .collect();
    observe(Progress::Condition);
    let seeking = completeness::seek(plane, &fibres, params);
    let weights = &seeking.weights;
    observe(Progress::Field);
    let (paths, outcomes, end_s) = match coordination {
        Coordination::Direct => {
            let routes: Vec<Vec<JointAngles>> = targets.iter().map(|&t| vec![t]).collect();
            let run = capf::run(plane, &start.angles, &routes, weights, params);
            (run.paths, run.outcomes, run.end_s)
        }
        Coordination::TwoPhase => {
            let folded: Vec<JointAngles> = plane
                .robots
                .iter()
                .zip(&start.angles)
                .map(|(r, &a)| if r.enabled { JointAngles::FOLDED } else { a })
                .collect();
            // Straight routes: retract-then-turn sequences measured worse
            // (33 of 380 robots arrived on 20 bench scenarios, against 137
            // with straight routes, both with l2 = 1).
            let fold_routes: Vec<Vec<JointAngles>> = folded.iter().map(|&f| vec![f]).collect();
            // Folded fibres are a pitch apart: the condition holds as given.
            let plain = vec![completeness::Weights::of(params); plane.len()];
            let fold = capf::run(plane, &start.angles, &fold_routes, &plain, params);
            let reached: Vec<JointAngles> =
                fold.paths.iter().map(|p| p.at(f64::INFINITY)).collect();
            let go_routes: Vec<Vec<JointAngles>> = targets.iter().map(|&t| vec![t]).collect();
            let go = capf::run(plane, &reached, &go_routes, weights, params);
            let offset = fold.end_s;
            let paths = fold
                .paths
                .into_iter()
                .zip(go.paths)
                .map(|(a, b)| RobotTrajectory {
                    robot: a.robot,
                    alpha: join(a.alpha, b.alpha, offset),
                    beta: join(a.beta, b.beta, offset),
                })
                .collect();
            // The second phase starts where the fold stopped, so a robot
            // it brings in has arrived whether or not its fold was
            // finished (counting only finished folds sent robots already
            // on their targets to the fallback: bench seeds 0, 3, 4, 5).
            let outcomes = fold
                .outcomes
                .iter()
                .zip(go.outcomes)
                .map(|(f, g)| RobotOutcome {
                    robot: g.robot,
                    arrived: g.arrived,
                    arrival_s: offset + g.arrival_s,
                    oscillations: f.oscillations + g.oscillations,
                    path_deg: f.path_deg + g.path_deg,
                    by_field: g.arrived,
                    reason: None,
                })
                .collect();
            (paths, outcomes, offset + go.end_s)
        }
    };
    let field = Finished {
        paths,
        outcomes,
        end_s,
        waves: 0,
        from_start: false,
    };
    let Finished {
        paths,
        mut outcomes,
        end_s,
        waves: fallback_waves,
        from_start: fallback_from_start,
    } = if params.fallback {
        fall_back(plane, start, field, &targets, params, observe)
    } else {
        field
    };
    // With the fallback on, every robot it leaves short has its reason.
    for (i, o) in outcomes.iter_mut().enumerate().filter(|_| !params.fallback) {
        if !o.arrived {
            let e = paths[i].at(f64::INFINITY);
            let off = (e.alpha - targets[i].alpha)
                .abs()
                .max((e.beta - targets[i].beta).abs());
            o.reason = Some(format!(
                "the field stopped it {off:.1} deg from its target and the fallback is off"
            ));
        }
    }
    let mut paths = paths;
    let g = &plane.geometry;
    let lower_bound_s = start
        .angles
        .iter()
        .zip(&targets)
        .map(|(&s, &t)| g.move_time_s(s, t))
        .fold(0.0, f64::max);
    // Without the fallback the plan is the field's alone, as the field
    // made it (what the paper's method does by itself).
    if params.fallback && params.straight_finish {
        shortcut::shorten(
            plane,
            &mut paths,
            &mut outcomes,
            &targets,
            params.hold_margin_mm * 0.2,
            params.time_step_s,
            (params.fine_shortening_from, lower_bound_s),
            observe,
        );
    }
    // Path length and oscillations (joint-velocity reversals) of the final
    // paths, whichever strategy made them.
    for (o, p) in outcomes.iter_mut().zip(&paths) {
        o.path_deg = 0.0;
        o.oscillations = 0;
        for joint in [&p.alpha, &p.beta] {
            let mut last_sign = 0.0;
            for w in joint.points.windows(2) {
                let d = w[1].1 - w[0].1;
                o.path_deg += d.abs();
                if d.abs() > 1e-6 {
                    let sign = d.signum();
                    if last_sign != 0.0 && sign != last_sign {
                        o.oscillations += 1;
                    }
                    last_sign = sign;
                }
            }
        }
    }
    let trajectory = Trajectory { robots: paths };
    observe(Progress::Verification);
    let verification = verify(plane, start, &trajectory, &VerifyOptions::default());
    let arrived = outcomes.iter().filter(|o| o.arrived).count();
    let coordination_time_s = if arrived == plane.len() {
        outcomes.iter().map(|o| o.arrival_s).fold(0.0, f64::max)
    } else {
        end_s
    };
    let outcome = Outcome {
        complete: arrived == plane.len() && verification.ok,
        arrived,
        coordination_time_s,
        lower_bound_s,
        time_ratio: if lower_bound_s > 0.0 {
            coordination_time_s / lower_bound_s
        } else {
            1.0
        },
        min_clearance_mm: verification.min_clearance_mm,
        modification_rounds: seeking.max_rounds(),
        condition_complete: seeking.complete(),
        fallback_waves,
        fallback_from_start,
        robots: outcomes,
    };
    Ok(Plan {
        trajectory,
        outcome,
        verification,
    })
}

/// A coordination, with or without the fallback.
struct Finished {
    paths: Vec<RobotTrajectory>,
    outcomes: Vec<RobotOutcome>,
    /// When it ends (s).
    end_s: f64,
    /// Fallback waves.
    waves: usize,
    /// Whether the fallback started from the start configuration.
    from_start: bool,
}

/// Brings in what the field left short, by one of two strategies: the
/// fallback from where the field stopped, or the fallback alone from the
/// start configuration (the field's motion dropped). When the fallback
/// would fold most of the robots anyway ([`fallback::from_start_pays`]),
/// the start is tried first: the field's time is saved. The other strategy
/// is tried when the first leaves a robot short. Tells `observe` how many
/// robots it brings in, if any.
fn fall_back(
    plane: &FocalPlane,
    start: &Configuration,
    field: Finished,
    targets: &[JointAngles],
    params: &CapfParams,
    observe: &dyn Fn(Progress),
) -> Finished {
    if field.outcomes.iter().all(|o| o.arrived) {
        return field;
    }
    let short: Vec<bool> = field.outcomes.iter().map(|o| !o.arrived).collect();
    observe(Progress::Fallback {
        short: short.iter().filter(|&&s| s).count(),
    });
    let from_start = |outcomes: &[RobotOutcome], limits: fallback::Limits| {
        let fresh: Vec<RobotTrajectory> = plane
            .robots
            .iter()
            .zip(&start.angles)
            .map(|(r, a)| RobotTrajectory {
                robot: r.id,
                alpha: JointPath::hold(a.alpha),
                beta: JointPath::hold(a.beta),
            })
            .collect();
        let waiting: Vec<RobotOutcome> = outcomes
            .iter()
            .enumerate()
            .map(|(i, o)| RobotOutcome {
                arrived: !plane.robots[i].enabled || start.angles[i] == targets[i],
                arrival_s: 0.0,
                reason: None,
                // `by_field` stays what the field did: the prediction's
                // measure, though its motion is dropped.
                ..o.clone()
            })
            .collect();
        Finished {
            from_start: true,
            ..finish(plane, fresh, waiting, 0.0, targets, params, limits)
        }
    };
    let from_field = |f: Finished| {
        let limits = fallback::Limits::DEFAULT;
        finish(plane, f.paths, f.outcomes, f.end_s, targets, params, limits)
    };
    let complete = |f: &Finished| f.outcomes.iter().all(|o| o.arrived);
    // The second if it brings more robots in (a complete one does, the
    // first having left some short).
    let better = |first: Finished, second: Finished| {
        let arrived = |f: &Finished| f.outcomes.iter().filter(|o| o.arrived).count();
        if arrived(&second) > arrived(&first) {
            second
        } else {
            first
        }
    };
    if params.fallback_from_start && fallback::from_start_pays(plane, &short) {
        let mut first = from_start(&field.outcomes, fallback::Limits::DEFAULT);
        if complete(&first) {
            return first;
        }
        // From the start nearly every robot is in one cluster, attempted
        // only in part on a plane past the limit: whole, it may bring all
        // in (`fallback::Limits::WHOLE`), sooner than from the field's end.
        if fallback::Limits::DEFAULT.bind(plane) {
            let whole = from_start(&field.outcomes, fallback::Limits::WHOLE);
            if complete(&whole) {
                return whole;
            }
            first = better(first, whole);
        }
        return better(first, from_field(field));
    }
    let outcomes = field.outcomes.clone();
    let first = from_field(field);
    if complete(&first) {
        return first;
    }
    better(first, from_start(&outcomes, fallback::Limits::DEFAULT))
}

/// Runs the fallback on what the field left short, if anything, within
/// `limits`: the paths, outcomes, end time (s) and fallback waves, from
/// where the field stopped.
fn finish(
    plane: &FocalPlane,
    mut paths: Vec<RobotTrajectory>,
    mut outcomes: Vec<RobotOutcome>,
    mut end_s: f64,
    targets: &[JointAngles],
    params: &CapfParams,
    limits: fallback::Limits,
) -> Finished {
    if outcomes.iter().all(|o| o.arrived) {
        return Finished {
            paths,
            outcomes,
            end_s,
            waves: 0,
            from_start: false,
        };
    }
    end_s = paths
        .iter()
        .map(RobotTrajectory::end_s)
        .fold(end_s, f64::max);
    let mut angles: Vec<JointAngles> = paths.iter().map(|p| p.at(f64::INFINITY)).collect();
    let mut arrival: Vec<Option<f64>> = outcomes
        .iter()
        .map(|o| o.arrived.then_some(o.arrival_s))
        .collect();
    // The fallback's cells keep a fifth of the hold margin: its moves are
    // searched with everything in reach standing still, and the verifier
    // has the last word.
    let report = fallback::resolve(
        plane,
        &mut angles,
        targets,
        &mut paths,
        &mut arrival,
        end_s,
        params.hold_margin_mm * 0.2,
        params.arrival_tolerance_deg,
        limits,
    );
    end_s = end_s.max(report.end_s);
    for (i, o) in outcomes.iter_mut().enumerate() {
        let e = paths[i].at(f64::INFINITY);
        o.arrived = (e.alpha - targets[i].alpha).abs() < params.arrival_tolerance_deg
            && (e.beta - targets[i].beta).abs() < params.arrival_tolerance_deg;
        if let Some(a) = arrival[i] {
            o.arrival_s = a;
        }
    }
    for (i, reason) in report.unresolved {
        outcomes[i].arrived = false;
        outcomes[i].reason = Some(reason);
    }
    Finished {
        paths,
        outcomes,
        end_s,
        waves: report.waves,
        from_start: false,
    }
}

/// `b` after `a`, its times shifted by `offset` (s).
fn join(mut a: JointPath, b: JointPath, offset: f64) -> JointPath {
    let last = a.points.last().copied().expect("paths have a point");
    if offset > last.0 {
        a.points.push((offset, last.1));
    }
    a.points
        .extend(b.points.into_iter().skip(1).map(|(t, d)| (t + offset, d)));
    a
}

fn check_configuration(plane: &FocalPlane, c: &Configuration, what: &str) -> Result<(), PlanError> {
    let what = what.to_string();
    plane
        .check_configuration(c)
        .map_err(|problem| match problem {
            ConfigurationProblem::Length { expected, found } => PlanError::Length {
                what,
                expected,
                found,
            },
            ConfigurationProblem::Angles { robot, alpha, beta } => PlanError::Angles {
                robot,
                what,
                alpha,
                beta,
            },
            ConfigurationProblem::Collides(contact) => PlanError::Collides { what, contact },
        })
}
