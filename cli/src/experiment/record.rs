//! One scenario of an experiment, run and recorded as one JSON line.

use std::time::Instant;

use csa_core::planner::Job;
use csa_core::planner::completeness::{MODIFICATION_STEPS, seek};
use csa_core::planner::revision::observed;
use csa_core::scenario::plane_radius_mm;
use csa_core::{AssignmentOptions, Distribution, FocalPlane, Scenario, ScenarioSpec, assign};
use serde::{Deserialize, Serialize};

use super::store::Header;
use super::suite::Case;

/// What one scenario gave. Everything but `timing` is a function of the
/// case, the seed and the parameters, so a rerun gives the same record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The case's name.
    pub case: String,
    /// The scenario's seed.
    pub seed: u64,
    /// Robots on the plane.
    pub robots: usize,
    /// Why the scenario could not be run, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Targets assigned.
    pub assigned: usize,
    /// The completeness condition held everywhere after the rounds.
    pub predicted: bool,
    /// The most modification rounds any neighbourhood needed (0 to 5).
    pub rounds: usize,
    /// The dl of the round that made the condition hold, when a round did.
    pub dl: Option<f64>,
    /// Neighbourhoods by the rounds they needed, 0 to 5 (5 includes those
    /// no round repaired): the unit of the paper's Table 2.
    pub neighbourhood_rounds: [usize; 6],
    /// Neighbourhoods no round repaired.
    pub unrepaired_neighbourhoods: usize,
    /// What the coordination achieved (absent with `--mode condition`).
    pub planned: Option<Planned>,
    /// Wall-clock times (ms): not reproducible, left out of comparisons.
    pub timing: Timing,
}

/// The coordination's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Planned {
    /// Every robot arrived and the plan verified.
    pub complete: bool,
    /// Every robot arrived by the field alone.
    pub field_complete: bool,
    /// Robots that arrived.
    pub arrived: usize,
    /// Robots the field alone brought in.
    pub by_field: usize,
    /// The independent verification passed.
    pub safe: bool,
    /// Smallest clearance over the motion (mm; none when nothing can touch).
    pub min_clearance_mm: Option<f64>,
    /// When the last robot arrived (s).
    pub coordination_s: f64,
    /// The kinematic lower bound (s).
    pub lower_bound_s: f64,
    /// Fallback waves used.
    pub fallback_waves: usize,
    /// Neighbourhoods by (condition, field): complete-complete,
    /// complete-incomplete, incomplete-complete, incomplete-incomplete.
    pub neighbourhoods: [usize; 4],
    /// When this plan left robots short and the run revises assignments:
    /// what the revisions gave (the fields above are the first plan's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revised: Option<RevisedPlan>,
}

/// The plan kept after revising the assignment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RevisedPlan {
    /// Revisions tried.
    pub revisions: usize,
    /// The kept plan is complete.
    pub complete: bool,
    /// Its robots that arrived.
    pub arrived: usize,
    /// Targets it assigns.
    pub assigned: usize,
    /// Targets its plan brings a fibre to.
    pub observed: usize,
    /// It verified.
    pub safe: bool,
    /// When its last robot arrived (s).
    pub coordination_s: f64,
}

/// Wall-clock times (ms, this machine).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Drawing and assigning the targets.
    pub assign_ms: f64,
    /// The completeness condition with its rounds.
    pub condition_ms: f64,
    /// Planning and verification (0 with `--mode condition`).
    pub plan_ms: f64,
    /// Revising the assignment and planning again (0 when not needed).
    #[serde(default)]
    pub revise_ms: f64,
}

/// Runs the run's case `c` on `seed`, on `plane` (the case's plane): the
/// header's mode says whether to plan or stop after the condition.
pub fn run(header: &Header, c: usize, plane: &FocalPlane, seed: u64) -> Record {
    let case = &header.cases[c];
    let mut record = Record {
        case: case.name.clone(),
        seed,
        robots: plane.len(),
        error: None,
        assigned: 0,
        predicted: false,
        rounds: 0,
        dl: None,
        neighbourhood_rounds: [0; 6],
        unrepaired_neighbourhoods: 0,
        planned: None,
        timing: Timing::default(),
    };
    if let Err(e) = fill(&mut record, header, case, plane, seed) {
        record.error = Some(e);
    }
    record
}

fn fill(
    record: &mut Record,
    header: &Header,
    case: &Case,
    plane: &FocalPlane,
    seed: u64,
) -> Result<(), String> {
    let params = &header.params;
    let ms = |clock: Instant| clock.elapsed().as_secs_f64() * 1e3;
    let clock = Instant::now();
    let radius = plane_radius_mm(plane);
    let spec = ScenarioSpec {
        distribution: if case.targets == "normal" {
            Distribution::normal_for(radius)
        } else {
            Distribution::uniform_for(radius)
        },
        envelope_mm: header.envelope_mm,
        ..ScenarioSpec::uniform(plane, seed)
    };
    let s = Scenario::generate(plane, &spec).map_err(|e| e.to_string())?;
    let options = AssignmentOptions {
        envelope_mm: header.envelope_mm,
        ..AssignmentOptions::default()
    };
    let a = assign(plane, &s.start, &s.targets, &options).map_err(|e| e.to_string())?;
    let targets = a.final_configuration();
    record.assigned = a.assigned;
    record.timing.assign_ms = ms(clock);
    let clock = Instant::now();
    let fibres: Vec<_> = (0..plane.len())
        .map(|i| plane.pose(i, targets.angles[i]).fibre)
        .collect();
    let seeking = seek(plane, &fibres, params);
    record.timing.condition_ms = ms(clock);
    record.predicted = seeking.verdicts.iter().all(|v| v.complete);
    record.rounds = seeking.max_rounds();
    record.dl =
        (record.predicted && record.rounds > 0).then(|| MODIFICATION_STEPS[record.rounds - 1]);
    for (&k, v) in seeking.rounds.iter().zip(&seeking.verdicts) {
        record.neighbourhood_rounds[k.min(5)] += 1;
        record.unrepaired_neighbourhoods += usize::from(!v.complete);
    }
    if header.mode == "condition" {
        return Ok(());
    }
    let coordination = crate::plan::coordination(&case.coordination)?;
    let clock = Instant::now();
    let p = csa_core::plan(plane, &s.start, &targets, coordination, params)
        .map_err(|e| e.to_string())?;
    record.timing.plan_ms = ms(clock);
    let o = &p.outcome;
    let mut neighbourhoods = [0; 4];
    for (c, verdict) in seeking.verdicts.iter().enumerate() {
        let field = plane.neighbourhood(c).iter().all(|&m| o.robots[m].by_field);
        neighbourhoods[2 * usize::from(!verdict.complete) + usize::from(!field)] += 1;
    }
    let by_field = o.robots.iter().filter(|r| r.by_field).count();
    record.planned = Some(Planned {
        complete: o.complete,
        field_complete: by_field == plane.len(),
        arrived: o.arrived,
        by_field,
        safe: p.verification.ok,
        min_clearance_mm: o.min_clearance_mm.is_finite().then_some(o.min_clearance_mm),
        coordination_s: o.coordination_time_s,
        lower_bound_s: o.lower_bound_s,
        fallback_waves: o.fallback_waves,
        neighbourhoods,
        revised: None,
    });
    if o.complete || header.revisions == 0 {
        return Ok(());
    }
    let clock = Instant::now();
    let job = Job {
        plane,
        start: &s.start,
        targets: &s.targets,
        options: &options,
        coordination,
        params,
        observe: &|_| {},
    };
    let r = job
        .revise(a, p, header.revisions)
        .map_err(|e| e.to_string())?;
    record.timing.revise_ms = ms(clock);
    let o = &r.plan.outcome;
    if let Some(planned) = &mut record.planned {
        planned.revised = Some(RevisedPlan {
            revisions: r.revisions.len(),
            complete: o.complete,
            arrived: o.arrived,
            assigned: r.assignment.assigned,
            observed: observed(&r.assignment, &r.plan),
            safe: r.plan.verification.ok,
            coordination_s: o.coordination_time_s,
        });
    }
    Ok(())
}
