//! What the planning worker computes, as plain functions over the core so
//! that they run (and are tested) natively too. `clock` gives milliseconds
//! (`performance.now()` in the worker); `progress` receives (done, total,
//! stage).

use std::cell::RefCell;

use csa_core::planner::completeness;
use csa_core::planner::revision::MAX_REVISIONS;
use csa_core::planner::{Job, Progress, Revised};
use csa_core::scenario::plane_radius_mm;
use csa_core::verify::{VerifyOptions, verify};
use csa_core::{
    AssignmentOptions, CapfParams, Catalog, Configuration, Coordination, Distribution, Field,
    FocalPlane, Layout, PlanDocument, PlateScale, RobotGeometry, Scenario, ScenarioSpec, SiteKind,
    StartKind, Strategy, Target, assign,
};

use crate::messages::{
    Case, Curves, LayoutChoice, MAX_ROBOTS, Planned, Setup, Sweep, TargetChoice,
};

/// Samples of the curves over a motion.
pub const CURVE_SAMPLES: usize = 200;

/// The plane of `setup`, disabled robots marked, joint speeds applied.
pub fn plane(setup: &Setup) -> Result<FocalPlane, String> {
    let layout = match &setup.layout {
        LayoutChoice::Bench => Layout::bench19(),
        LayoutChoice::Hex { n } => {
            if *n == 0 || *n > MAX_ROBOTS {
                return Err(format!(
                    "hex of {n} robots: the console plans 1 to {MAX_ROBOTS} robots"
                ));
            }
            Layout::hex(*n, csa_core::layout::DEFAULT_PITCH_MM)
        }
        LayoutChoice::Csv { name, text } => {
            let l = Layout::from_csv(text).map_err(|e| format!("{name}: {e}"))?;
            let n = l.count(SiteKind::Robot) + l.count(SiteKind::Disabled);
            if n > MAX_ROBOTS {
                return Err(format!(
                    "{name}: {n} robots; the console plans at most {MAX_ROBOTS}"
                ));
            }
            l
        }
    };
    let layout = layout
        .with_kind(&setup.disabled, SiteKind::Disabled)
        .map_err(|unknown| format!("disabled: no robot {unknown:?} on this plane"))?;
    let (a, b) = setup.speeds_dps;
    if !(a.is_finite() && a > 0.0 && b.is_finite() && b > 0.0) {
        return Err(format!(
            "joint speeds must be above 0 deg/s, got {a} and {b}"
        ));
    }
    let mut geometry = RobotGeometry::paper_bench();
    geometry.alpha_speed_dps = a;
    geometry.beta_speed_dps = b;
    Ok(FocalPlane::new(&layout, geometry))
}

fn options(setup: &Setup) -> Result<AssignmentOptions, String> {
    let strategy = Strategy::parse(&setup.strategy).ok_or_else(|| {
        format!(
            "unknown assignment {:?}; expected optimal, nearest or max-distribution",
            setup.strategy
        )
    })?;
    Ok(AssignmentOptions {
        strategy,
        envelope_mm: setup.fibre_spacing_mm,
        ..AssignmentOptions::default()
    })
}

/// The start and the targets of `setup` on `plane` for `seed`.
fn targets(
    setup: &Setup,
    plane: &FocalPlane,
    seed: u64,
    options: &AssignmentOptions,
) -> Result<(Configuration, Vec<Target>), String> {
    let distribution = match &setup.targets {
        TargetChoice::Uniform => Distribution::uniform_for(plane_radius_mm(plane)),
        TargetChoice::Normal => Distribution::normal_for(plane_radius_mm(plane)),
        TargetChoice::Catalog {
            name,
            text,
            ra_deg,
            dec_deg,
            plate_scale,
        } => {
            let catalog = Catalog::from_csv(text).map_err(|e| format!("{name}: {e}"))?;
            if !(ra_deg.is_finite() && dec_deg.is_finite() && (-90.0..=90.0).contains(dec_deg)) {
                return Err(format!(
                    "field centre RA {ra_deg}, Dec {dec_deg}: expected degrees, Dec within +-90"
                ));
            }
            let mut field = match plate_scale.as_str() {
                "apo" => Field::apo(*ra_deg, *dec_deg),
                "lco" => Field::lco(*ra_deg, *dec_deg),
                other => return Err(format!("plate scale {other:?}: expected apo or lco")),
            };
            field.plate_scale = PlateScale::parse(plate_scale).unwrap_or(field.plate_scale);
            let start = Configuration::folded(plane.len());
            let (targets, _) = catalog.reachable_targets(&field, plane, &start, &options.reach);
            if targets.is_empty() {
                return Err(format!(
                    "{name}: no target of the catalog falls within reach of a robot at this field centre"
                ));
            }
            return Ok((start, targets));
        }
    };
    let spec = ScenarioSpec {
        distribution,
        start: StartKind::Previous,
        envelope_mm: options.envelope_mm,
        ..ScenarioSpec::uniform(plane, seed)
    };
    let s = Scenario::generate(plane, &spec).map_err(|e| e.to_string())?;
    Ok((s.start, s.targets))
}

/// Assigns, checks, coordinates and verifies `setup`'s scenario.
pub fn plan(
    setup: &Setup,
    clock: &dyn Fn() -> f64,
    progress: &mut dyn FnMut(u32, u32, &str),
) -> Result<Planned, String> {
    setup.params.validate().map_err(|e| e.to_string())?;
    progress(0, 3, "drawing the targets");
    let plane = plane(setup)?;
    let options = options(setup)?;
    let (mut start, targets) = targets(setup, &plane, setup.seed, &options)?;
    if let Some(from) = &setup.start {
        if from.len() != plane.len() {
            return Err(format!(
                "the bench has {} robots, this plane {}: choose the bench's layout",
                from.len(),
                plane.len()
            ));
        }
        start = Configuration {
            angles: from.clone(),
        };
    }
    progress(1, 3, "assigning targets");
    let t0 = clock();
    let a = assign(&plane, &start, &targets, &options).map_err(|e| e.to_string())?;
    let assignment_ms = clock() - t0;
    progress(2, 3, "coordinating and verifying");
    let t1 = clock();
    // The planner only lends its observer a shared reference.
    let progress = RefCell::new(progress);
    let observe = |p: Progress| (progress.borrow_mut())(2, 3, &p.to_string());
    let job = Job {
        plane: &plane,
        start: &start,
        targets: &targets,
        options: &options,
        coordination: setup.coordination,
        params: &setup.params,
        observe: &observe,
    };
    let Revised {
        assignment: a,
        plan: p,
        revisions,
    } = job.plan(a, MAX_REVISIONS).map_err(|e| e.to_string())?;
    let goal = a.final_configuration();
    let planning_ms = clock() - t1;
    let document = PlanDocument::new(&plane, &start, &goal, setup.coordination, &setup.params, p);
    let mut planned = describe(&plane, document, &setup.params);
    planned.assigned = a.assigned;
    planned.assignment_ms = assignment_ms;
    planned.planning_ms = planning_ms;
    planned.revisions = revisions;
    (progress.borrow_mut())(3, 3, "done");
    Ok(planned)
}

/// The completeness condition and its modification rounds for targets at
/// `target_xy` (mm, plane order) with `params`: what the page redraws as a
/// parameter moves.
pub fn condition(
    plane: &FocalPlane,
    target_xy: &[(f64, f64)],
    params: &CapfParams,
) -> completeness::Seeking {
    let targets: Vec<glam::DVec2> = target_xy
        .iter()
        .map(|&(x, y)| glam::DVec2::new(x, y))
        .collect();
    completeness::seek(plane, &targets, params)
}

/// The page's view of a plan document on `plane`: target positions, the
/// condition per neighbourhood, the curves.
fn describe(plane: &FocalPlane, document: PlanDocument, params: &CapfParams) -> Planned {
    let fibres: Vec<_> = (0..plane.len())
        .map(|i| plane.pose(i, document.targets.angles[i]).fibre)
        .collect();
    let seeking = completeness::seek(plane, &fibres, params);
    let curves = curves(plane, &document);
    Planned {
        target_xy: fibres.iter().map(|p| (p.x, p.y)).collect(),
        verdicts: seeking.verdicts,
        rounds: seeking.rounds,
        curves,
        assigned: 0,
        assignment_ms: 0.0,
        planning_ms: 0.0,
        revisions: Vec::new(),
        document,
    }
}

/// The fraction of working robots on target and the smallest clearance at
/// [`CURVE_SAMPLES`] times over the motion.
pub fn curves(plane: &FocalPlane, document: &PlanDocument) -> Curves {
    let trajectory = &document.plan.trajectory;
    let duration = trajectory.duration_s().max(1e-9);
    let tolerance = document.params.arrival_tolerance_deg.max(0.1);
    let working: Vec<usize> = (0..plane.len())
        .filter(|&i| plane.robots[i].enabled)
        .collect();
    // Per robot (plane order), its entry in the trajectory.
    let mut index: Vec<Option<usize>> = vec![None; plane.len()];
    for (j, r) in trajectory.robots.iter().enumerate() {
        if let Some(i) = plane.index_of(r.robot) {
            index[i] = Some(j);
        }
    }
    let mut out = Curves::default();
    for k in 0..=CURVE_SAMPLES {
        let t = duration * k as f64 / CURVE_SAMPLES as f64;
        let config = Configuration {
            angles: (0..plane.len())
                .map(|i| index[i].map_or(document.start.angles[i], |j| trajectory.robots[j].at(t)))
                .collect(),
        };
        let on = working
            .iter()
            .filter(|&&i| {
                let (a, g) = (config.angles[i], document.targets.angles[i]);
                (a.alpha - g.alpha).abs() <= tolerance && (a.beta - g.beta).abs() <= tolerance
            })
            .count();
        let c = plane.min_clearance(&config).clearance_mm;
        out.t_s.push(t);
        out.on_target.push(on as f64 / working.len().max(1) as f64);
        out.clearance_mm.push(c.is_finite().then_some(c));
    }
    out
}

/// Reads a plan file and verifies it on `setup`'s plane, independently of
/// what it says of itself.
pub fn open(setup: &Setup, text: &str) -> Result<Planned, String> {
    let plane = plane(setup)?;
    let mut document = PlanDocument::from_json(text).map_err(|e| e.to_string())?;
    document.check_plane(&plane).map_err(|e| e.to_string())?;
    let report = verify(
        &plane,
        &document.start,
        &document.plan.trajectory,
        &VerifyOptions::default(),
    );
    document.plan.verification = report;
    let params = document.params;
    Ok(describe(&plane, document, &params))
}

/// The value of the parameter `field` (as [`set_param`] names them; NaN for
/// an unknown name).
pub fn get_param(setup: &Setup, field: &str) -> f64 {
    let p: &CapfParams = &setup.params;
    match field {
        "l1" => p.l1,
        "l2" => p.l2,
        "l3" => p.l3,
        "envelope_mm" => p.envelope_mm,
        "safety_mm" => p.safety_mm,
        "gain" => p.gain,
        "time_step_s" => p.time_step_s,
        "sub_steps" => p.sub_steps as f64,
        "hold_margin_mm" => p.hold_margin_mm,
        "arrival_tolerance_deg" => p.arrival_tolerance_deg,
        "max_time_s" => p.max_time_s,
        "completeness_tolerance_mm" => p.completeness_tolerance_mm,
        "deadlock_s" => p.deadlock_s,
        "fallback" => f64::from(u8::from(p.fallback)),
        "fallback_from_start" => f64::from(u8::from(p.fallback_from_start)),
        "straight_finish" => f64::from(u8::from(p.straight_finish)),
        "alpha_speed_dps" => setup.speeds_dps.0,
        "beta_speed_dps" => setup.speeds_dps.1,
        "fibre_spacing_mm" => setup.fibre_spacing_mm,
        _ => f64::NAN,
    }
}

/// Sets the `CapfParams` field `name` (or a joint speed, `alpha_speed_dps`
/// / `beta_speed_dps`, or the assignment's `fibre_spacing_mm`) to `value`.
pub fn set_param(setup: &mut Setup, name: &str, value: f64) -> Result<(), String> {
    let p = &mut setup.params;
    match name {
        "l1" => p.l1 = value,
        "l2" => p.l2 = value,
        "l3" => p.l3 = value,
        "envelope_mm" => p.envelope_mm = value,
        "safety_mm" => p.safety_mm = value,
        "gain" => p.gain = value,
        "time_step_s" => p.time_step_s = value,
        "sub_steps" => p.sub_steps = value.round().max(0.0) as u32,
        "hold_margin_mm" => p.hold_margin_mm = value,
        "arrival_tolerance_deg" => p.arrival_tolerance_deg = value,
        "max_time_s" => p.max_time_s = value,
        "completeness_tolerance_mm" => p.completeness_tolerance_mm = value,
        "deadlock_s" => p.deadlock_s = value,
        // 1 on, 0 off (a link's `fallback=0`).
        "fallback" => p.fallback = value != 0.0,
        "fallback_from_start" => p.fallback_from_start = value != 0.0,
        "straight_finish" => p.straight_finish = value != 0.0,
        "alpha_speed_dps" => setup.speeds_dps.0 = value,
        "beta_speed_dps" => setup.speeds_dps.1 = value,
        "fibre_spacing_mm" => setup.fibre_spacing_mm = value,
        other => return Err(format!("no parameter {other:?}")),
    }
    Ok(())
}

/// The explore view's runs: `scenarios` scenarios from `setup.seed` on,
/// direct and two-phase, for each swept value (or the setup's own).
pub fn explore(
    setup: &Setup,
    scenarios: u32,
    sweep: Option<&Sweep>,
    progress: &mut dyn FnMut(u32, u32, &str),
) -> Result<Vec<Case>, String> {
    if scenarios == 0 || scenarios > 10_000 {
        return Err(format!("scenarios: 1 to 10000, got {scenarios}"));
    }
    let values: Vec<Option<f64>> = match sweep {
        Some(s) if s.values.is_empty() => return Err("the sweep has no values".into()),
        Some(s) => s.values.iter().map(|&v| Some(v)).collect(),
        None => vec![None],
    };
    let plane = plane(setup)?;
    let options = options(setup)?;
    let coordinations = [Coordination::Direct, Coordination::TwoPhase];
    let total = values.len() as u32 * scenarios * coordinations.len() as u32;
    let mut done = 0;
    let mut cases = Vec::new();
    for value in values {
        let mut s = setup.clone();
        if let (Some(v), Some(sweep)) = (value, sweep) {
            set_param(&mut s, &sweep.param, v)?;
        }
        s.params.validate().map_err(|e| match value {
            Some(v) => format!("{} = {v}: {e}", sweep.map_or("", |s| s.param.as_str())),
            None => e.to_string(),
        })?;
        let plane = if s.speeds_dps == setup.speeds_dps {
            plane.clone()
        } else {
            self::plane(&s)?
        };
        for coordination in coordinations {
            let mut case = Case {
                coordination: match coordination {
                    Coordination::Direct => "direct".into(),
                    Coordination::TwoPhase => "two-phase".into(),
                },
                value,
                ..Case::default()
            };
            for k in 0..scenarios {
                let seed = s.seed.wrapping_add(k as u64);
                let (start, targets) = targets(&s, &plane, seed, &options)?;
                let a = assign(&plane, &start, &targets, &options).map_err(|e| e.to_string())?;
                let p = csa_core::plan(
                    &plane,
                    &start,
                    &a.final_configuration(),
                    coordination,
                    &s.params,
                )
                .map_err(|e| e.to_string())?;
                case.scenarios += 1;
                case.rounds.push(p.outcome.modification_rounds);
                if p.outcome.complete {
                    case.complete += 1;
                    case.times_s.push(p.outcome.coordination_time_s);
                    if p.outcome.fallback_waves == 0 {
                        case.field_alone += 1;
                    }
                }
                done += 1;
                progress(
                    done,
                    total,
                    &format!("{} scenario {}", case.coordination, k + 1),
                );
            }
            cases.push(case);
        }
    }
    Ok(cases)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::LayoutChoice;

    fn no_clock() -> f64 {
        0.0
    }

    #[test]
    fn the_bench_plans_complete_with_its_curves() {
        let mut stages = Vec::new();
        let p = plan(&Setup::default(), &no_clock, &mut |d, t, s| {
            stages.push((d, t, s.to_string()))
        })
        .unwrap();
        assert!(p.document.plan.outcome.complete);
        assert_eq!(p.verdicts.len(), 19);
        assert_eq!(p.target_xy.len(), 19);
        assert_eq!(*p.curves.on_target.last().unwrap(), 1.0);
        assert!(p.curves.on_target[0] < 1.0);
        assert_eq!(stages.last().unwrap().0, 3);
        // The file it makes opens and verifies.
        let back = open(&Setup::default(), &p.document.to_json()).unwrap();
        assert!(back.document.plan.verification.ok);
    }

    #[test]
    fn bad_inputs_say_what_is_wrong() {
        let mut s = Setup::default();
        s.params.safety_mm = 8.0;
        let e = plan(&s, &no_clock, &mut |_, _, _| {}).unwrap_err();
        assert!(
            e.contains("safety radius d = 8 mm must be smaller than the envelope D = 7 mm"),
            "{e}"
        );
        let big = Setup {
            layout: LayoutChoice::Hex { n: 50_000 },
            ..Setup::default()
        };
        assert!(plane(&big).unwrap_err().contains("1 to 20000"));
        let csv = Setup {
            layout: LayoutChoice::Csv {
                name: "mine.csv".into(),
                text: "id,x_mm,y_mm,kind\n1,zero,0,robot\n".into(),
            },
            ..Setup::default()
        };
        assert!(plane(&csv).unwrap_err().starts_with("mine.csv: "));
        let unknown = Setup {
            disabled: vec![99],
            ..Setup::default()
        };
        assert!(plane(&unknown).unwrap_err().contains("[99]"));
        assert!(set_param(&mut Setup::default(), "l9", 1.0).is_err());
    }

    #[test]
    fn a_plan_can_start_from_the_bench() {
        let mut from = Configuration::folded(19).angles;
        from[3] = csa_core::robot::JointAngles::new(30.0, 170.0);
        let s = Setup {
            start: Some(from.clone()),
            ..Setup::default()
        };
        let p = plan(&s, &no_clock, &mut |_, _, _| {}).unwrap();
        assert_eq!(p.document.start.angles, from);
        let wrong = Setup {
            start: Some(vec![from[0]; 7]),
            ..Setup::default()
        };
        assert!(
            plan(&wrong, &no_clock, &mut |_, _, _| {})
                .unwrap_err()
                .contains("the bench has 7 robots")
        );
    }

    #[test]
    fn a_catalog_gives_the_targets() {
        // A grid of stars within 0.12 deg of the field centre.
        let mut csv = String::from("ra,dec\n");
        for i in -4..=4 {
            for j in -4..=4 {
                csv += &format!("{},{}\n", 150.0 + i as f64 * 0.03, 2.0 + j as f64 * 0.03);
            }
        }
        let catalog = |text: String| Setup {
            targets: TargetChoice::Catalog {
                name: "stars.csv".into(),
                text,
                ra_deg: 150.0,
                dec_deg: 2.0,
                plate_scale: "apo".into(),
            },
            ..Setup::default()
        };
        let p = plan(&catalog(csv), &no_clock, &mut |_, _, _| {}).unwrap();
        assert!(p.assigned > 0, "targets from the catalog");
        let bad = plan(
            &catalog("ra,dec\n150,north\n".into()),
            &no_clock,
            &mut |_, _, _| {},
        )
        .unwrap_err();
        assert!(bad.starts_with("stars.csv: "), "{bad}");
    }

    #[test]
    fn explore_counts_each_case() {
        let sweep = Sweep {
            param: "l2".into(),
            values: vec![1.0, 3.0],
        };
        let mut seen = 0;
        let cases = explore(&Setup::default(), 2, Some(&sweep), &mut |d, t, _| {
            seen = d;
            assert_eq!(t, 8);
        })
        .unwrap();
        assert_eq!(seen, 8);
        assert_eq!(cases.len(), 4);
        assert!(
            cases
                .iter()
                .all(|c| c.scenarios == 2 && c.rounds.len() == 2)
        );
        assert_eq!(cases[1].coordination, "two-phase");
        assert_eq!(cases[2].value, Some(3.0));
    }
}

#[cfg(test)]
mod condition_tests {
    use super::*;

    #[test]
    fn the_condition_moves_with_the_envelope() {
        let p = plan(&Setup::default(), &|| 0.0, &mut |_, _, _| {}).unwrap();
        let plane = plane(&Setup::default()).unwrap();
        let held = |params: &CapfParams| {
            condition(&plane, &p.target_xy, params)
                .verdicts
                .iter()
                .filter(|v| v.complete)
                .count()
        };
        let wide = CapfParams {
            envelope_mm: 12.0,
            ..CapfParams::default()
        };
        assert!(
            held(&wide) < held(&CapfParams::default()),
            "a wider envelope D fails more neighbourhoods"
        );
    }

    #[test]
    fn fibres_kept_the_envelope_apart_hold_the_condition() {
        // Over a few seeds of the bench: where adjacent fibres are drawn
        // and assigned D = 7 mm apart, no pair of adjacent targets is
        // inside the envelope, and far fewer neighbourhoods fail.
        let failing = |spacing_mm: f64| -> usize {
            (1..=4)
                .map(|seed| {
                    let setup = Setup {
                        seed,
                        fibre_spacing_mm: spacing_mm,
                        ..Setup::default()
                    };
                    let plane = plane(&setup).unwrap();
                    let options = options(&setup).unwrap();
                    let (start, targets) = targets(&setup, &plane, seed, &options).unwrap();
                    let goal = assign(&plane, &start, &targets, &options)
                        .unwrap()
                        .final_configuration();
                    let fibres: Vec<_> = (0..plane.len())
                        .map(|i| plane.pose(i, goal.angles[i]).fibre)
                        .collect();
                    completeness::seek(&plane, &fibres, &setup.params)
                        .verdicts
                        .iter()
                        .filter(|v| !v.complete)
                        .count()
                })
                .sum()
        };
        let (five, seven) = (failing(5.0), failing(7.0));
        assert!(
            seven * 3 < five,
            "{seven} failing with 7 mm, {five} with 5 mm"
        );
    }

    #[test]
    fn a_negative_fibre_spacing_is_refused() {
        let setup = Setup {
            fibre_spacing_mm: -1.0,
            ..Setup::default()
        };
        let e = plan(&setup, &|| 0.0, &mut |_, _, _| {}).err().unwrap();
        assert!(e.contains("envelope"), "{e}");
    }
}
