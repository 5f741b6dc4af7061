//! What an experiment's records add up to, per case: the quantities of the
//! paper's tables and figures.

use serde::Serialize;

use super::record::Record;
use super::store::Header;
use csa_core::planner::completeness::MODIFICATION_STEPS;

/// One case's totals.
#[derive(Clone, Debug, Default, Serialize)]
pub struct CaseSummary {
    /// The case.
    pub case: String,
    /// Robots on its plane.
    pub robots: usize,
    /// Scenarios recorded.
    pub scenarios: usize,
    /// Scenarios that could not be run (bad draw, planner error).
    pub errors: usize,
    /// Scenarios by the most modification rounds a neighbourhood needed, 0
    /// to 5 (the paper's Table 2; 5 includes those no round repaired).
    pub rounds: [usize; 6],
    /// Scenarios the rounds did not repair.
    pub unrepaired: usize,
    /// Scenarios repaired, by the dl that did it (the paper's Fig. 6).
    pub repaired_by_dl: [usize; 5],
    /// Neighbourhoods by the rounds they needed, mean per scenario (the
    /// paper's Table 2 counts neighbourhoods: its rows sum to the robots).
    pub neighbourhood_rounds_mean: [f64; 6],
    /// Neighbourhoods no round repaired, mean per scenario.
    pub unrepaired_neighbourhoods_mean: f64,
    /// Scenarios whose condition held (after rounds).
    pub predicted_complete: usize,
    /// Scenarios coordinated (`--mode plan`).
    pub planned: usize,
    /// Complete plans: every robot arrived and the plan verified.
    pub complete: usize,
    /// Complete by the field alone.
    pub field_complete: usize,
    /// Plans that left robots short and had their assignment revised.
    pub revised: usize,
    /// Complete in the end: complete, or complete after a revision.
    pub complete_revised: usize,
    /// Over the revised scenarios: targets observed (a fibre on them) in
    /// the end, targets the kept assignments give, targets the first
    /// assignments gave.
    pub revised_observed: [usize; 3],
    /// Plans that failed verification (must be 0).
    pub unsafe_plans: usize,
    /// Robots arrived, of robots planned.
    pub robots_arrived: usize,
    /// Robots the field alone brought in.
    pub robots_by_field: usize,
    /// Robots in planned scenarios.
    pub robots_planned: usize,
    /// Condition (rows: predicted complete, incomplete) against the field
    /// alone (columns: complete, incomplete), per scenario.
    pub scenario_confusion: [[usize; 2]; 2],
    /// The same per neighbourhood.
    pub neighbourhood_confusion: [[usize; 2]; 2],
    /// Mean coordination time of complete plans (s).
    pub mean_coordination_s: Option<f64>,
    /// Mean coordination time over the kinematic lower bound, complete plans.
    pub mean_time_ratio: Option<f64>,
    /// Smallest clearance over every plan (mm).
    pub min_clearance_mm: Option<f64>,
    /// Coordination times of complete plans (s), ascending (for plots).
    pub coordination_times_s: Vec<f64>,
    /// Median wall time per scenario: assign, condition, plan (ms).
    pub median_ms: [f64; 3],
}

/// Per case of `header`, its records' totals.
pub fn summarise(header: &Header, records: &[Record]) -> Vec<CaseSummary> {
    header
        .cases
        .iter()
        .map(|case| {
            let rs: Vec<&Record> = records.iter().filter(|r| r.case == case.name).collect();
            one(&case.name, &rs)
        })
        .collect()
}

fn one(name: &str, rs: &[&Record]) -> CaseSummary {
    let mut s = CaseSummary {
        case: name.into(),
        robots: rs.first().map_or(0, |r| r.robots),
        scenarios: rs.len(),
        ..CaseSummary::default()
    };
    let (mut ratios, mut times) = (Vec::new(), Vec::new());
    for r in rs {
        if r.error.is_some() {
            s.errors += 1;
            continue;
        }
        s.rounds[r.rounds.min(5)] += 1;
        for (m, &n) in s
            .neighbourhood_rounds_mean
            .iter_mut()
            .zip(&r.neighbourhood_rounds)
        {
            *m += n as f64;
        }
        s.unrepaired_neighbourhoods_mean += r.unrepaired_neighbourhoods as f64;
        if r.predicted {
            s.predicted_complete += 1;
        } else {
            s.unrepaired += 1;
        }
        if let Some(dl) = r.dl
            && let Some(k) = MODIFICATION_STEPS.iter().position(|&x| x == dl)
        {
            s.repaired_by_dl[k] += 1;
        }
        let Some(p) = &r.planned else { continue };
        s.planned += 1;
        s.complete += usize::from(p.complete);
        s.complete_revised +=
            usize::from(p.complete || p.revised.as_ref().is_some_and(|v| v.complete));
        if let Some(v) = &p.revised {
            s.revised += 1;
            s.revised_observed[0] += v.observed;
            s.revised_observed[1] += v.assigned;
            s.revised_observed[2] += r.assigned;
            s.unsafe_plans += usize::from(!v.safe);
        }
        s.field_complete += usize::from(p.field_complete);
        s.unsafe_plans += usize::from(!p.safe);
        s.robots_arrived += p.arrived;
        s.robots_by_field += p.by_field;
        s.robots_planned += r.robots;
        s.scenario_confusion[usize::from(!r.predicted)][usize::from(!p.field_complete)] += 1;
        for (k, n) in p.neighbourhoods.iter().enumerate() {
            s.neighbourhood_confusion[k / 2][k % 2] += n;
        }
        if let Some(c) = p.min_clearance_mm {
            s.min_clearance_mm = Some(s.min_clearance_mm.map_or(c, |m: f64| m.min(c)));
        }
        if p.complete {
            times.push(p.coordination_s);
            if p.lower_bound_s > 0.0 {
                ratios.push(p.coordination_s / p.lower_bound_s);
            }
        }
    }
    let ran = (s.scenarios - s.errors).max(1) as f64;
    for m in &mut s.neighbourhood_rounds_mean {
        *m /= ran;
    }
    s.unrepaired_neighbourhoods_mean /= ran;
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    s.mean_coordination_s = mean(&times);
    s.mean_time_ratio = mean(&ratios);
    times.sort_by(f64::total_cmp);
    s.coordination_times_s = times;
    let median = |f: fn(&Record) -> f64| {
        let mut v: Vec<f64> = rs.iter().map(|r| f(r)).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    s.median_ms = [
        median(|r| r.timing.assign_ms),
        median(|r| r.timing.condition_ms),
        median(|r| r.timing.plan_ms),
    ];
    s
}

/// The summary as text, one paragraph per case.
pub fn print(header: &Header, summaries: &[CaseSummary]) {
    println!(
        "suite {} ({} mode), {} scenarios per case from seed {}{}",
        header.suite,
        header.mode,
        header.trials,
        header.first_seed,
        header
            .shard
            .map(|s| format!(", shard {s}"))
            .unwrap_or_default()
    );
    for s in summaries {
        println!(
            "{} ({} robots): {} scenarios{}",
            s.case,
            s.robots,
            s.scenarios,
            if s.errors > 0 {
                format!(", {} could not be run", s.errors)
            } else {
                String::new()
            }
        );
        println!(
            "  modification rounds (0..5): {:?}; condition holds in {}, repaired by dl {:?}: {:?}, not repaired {}",
            s.rounds, s.predicted_complete, MODIFICATION_STEPS, s.repaired_by_dl, s.unrepaired
        );
        println!(
            "  neighbourhoods by rounds, mean per scenario: {}; not repaired {:.1}",
            s.neighbourhood_rounds_mean
                .iter()
                .map(|m| format!("{m:.1}"))
                .collect::<Vec<_>>()
                .join(" / "),
            s.unrepaired_neighbourhoods_mean
        );
        if s.planned == 0 {
            continue;
        }
        println!(
            "  complete {} of {} (by the field alone {}); unsafe plans {}; robots arrived {} of {} (by the field {})",
            s.complete,
            s.planned,
            s.field_complete,
            s.unsafe_plans,
            s.robots_arrived,
            s.robots_planned,
            s.robots_by_field
        );
        for (what, m) in [
            ("scenarios", s.scenario_confusion),
            ("neighbourhoods", s.neighbourhood_confusion),
        ] {
            println!(
                "  condition vs field alone, {what}: predicted complete {}+{} (field complete+incomplete), predicted incomplete {}+{}",
                m[0][0], m[0][1], m[1][0], m[1][1]
            );
        }
        match (s.mean_coordination_s, s.mean_time_ratio) {
            (Some(t), Some(r)) => println!(
                "  complete plans: mean coordination {t:.1} s, {r:.2}x the kinematic lower bound"
            ),
            _ => println!("  complete plans: none"),
        }
        println!(
            "  median per scenario: assign {:.1} ms, condition {:.1} ms, plan and verify {:.1} ms",
            s.median_ms[0], s.median_ms[1], s.median_ms[2]
        );
    }
}
