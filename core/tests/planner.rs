//! The CAPF planner: single robots, a head-on swap, scenarios, bad input.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::verify::{VerifyOptions, verify};
use csa_core::{
    AssignmentOptions, CapfParams, Configuration, Coordination, FocalPlane, JointAngles, Layout,
    PlanError, Progress, RobotGeometry, Scenario, ScenarioSpec, assign, plan, plan_observed,
};
use glam::DVec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn a_lone_robot_reaches_any_target_from_any_start() {
    let plane = FocalPlane::new(&Layout::hex(1, 22.4), RobotGeometry::paper_bench());
    let g = plane.geometry.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for _ in 0..40 {
        let start = JointAngles::new(rng.random_range(0.0..360.0), rng.random_range(0.0..360.0));
        let angle = rng.random_range(0.0..std::f64::consts::TAU);
        let r = rng.random_range(g.min_reach_mm()..g.max_reach_mm());
        let point = r * DVec2::new(angle.cos(), angle.sin());
        let branch = if rng.random_bool(0.5) {
            csa_core::Branch::Left
        } else {
            csa_core::Branch::Right
        };
        let target = g.inverse(DVec2::ZERO, point, branch).unwrap();
        let p = plan(
            &plane,
            &Configuration {
                angles: vec![start],
            },
            &Configuration {
                angles: vec![target],
            },
            Coordination::Direct,
            &CapfParams::default(),
        )
        .unwrap();
        assert!(p.outcome.complete, "{start:?} -> {target:?}");
        assert!(p.verification.ok, "{:?}", p.verification.violations);
        let end = p.trajectory.robots[0].at(f64::INFINITY);
        assert!(g.fibre(DVec2::ZERO, end).distance(point) < 0.01);
        assert!(p.outcome.coordination_time_s <= 1.3 * p.outcome.lower_bound_s + 2.0);
    }
}

#[test]
fn two_robots_swapping_sides_pass_without_touching() {
    let plane = FocalPlane::new(&Layout::hex(2, 22.4), RobotGeometry::paper_bench());
    let g = &plane.geometry;
    let (b1, b2) = (plane.robots[0].base, plane.robots[1].base);
    // Each starts reaching towards the other's side and must end on its own
    // far side: their arms have to pass each other.
    let start = Configuration {
        angles: vec![
            JointAngles::new(20.0, 340.0),
            JointAngles::new(200.0, 340.0),
        ],
    };
    let targets = Configuration {
        angles: vec![
            g.inverse(b1, b1 + DVec2::new(-15.0, 3.0), csa_core::Branch::Left)
                .unwrap(),
            g.inverse(b2, b2 + DVec2::new(15.0, -3.0), csa_core::Branch::Left)
                .unwrap(),
        ],
    };
    let p = plan(
        &plane,
        &start,
        &targets,
        Coordination::Direct,
        &CapfParams::default(),
    )
    .unwrap();
    assert!(p.outcome.complete, "{:?}", p.outcome);
    assert!(p.verification.ok, "{:?}", p.verification.violations);
    assert!(p.verification.min_clearance_mm >= 0.0);
}

#[test]
fn bench_scenarios_plan_safely() {
    // Nothing the planner returns collides; a robot short of its target is
    // reported with the reason; a complete plan brings every robot exactly
    // (within the arrival tolerance) onto its target.
    let plane = FocalPlane::bench19();
    let params = CapfParams {
        max_time_s: 40.0,
        ..CapfParams::default()
    };
    for seed in 0..3 {
        let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
        let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
        for coordination in [Coordination::Direct, Coordination::TwoPhase] {
            let p = plan(
                &plane,
                &s.start,
                &a.final_configuration(),
                coordination,
                &params,
            )
            .unwrap();
            assert!(
                p.verification.ok,
                "seed {seed}: {:?}",
                p.verification.violations
            );
            assert!(p.verification.min_clearance_mm >= 0.0);
            assert!(p.outcome.arrived >= 1, "seed {seed}: nobody arrived");
            let targets = a.final_configuration();
            for (i, r) in p.outcome.robots.iter().enumerate() {
                let end = p.trajectory.robots[i].at(f64::INFINITY);
                let on_target = (end.alpha - targets.angles[i].alpha).abs() < 0.01
                    && (end.beta - targets.angles[i].beta).abs() < 0.01;
                assert_eq!(r.arrived, on_target, "seed {seed} robot {}", r.robot);
                assert_eq!(r.arrived, r.reason.is_none(), "seed {seed}: {r:?}");
            }
            assert_eq!(
                p.outcome.complete,
                p.outcome.arrived == 19 && p.verification.ok
            );
            assert!(p.outcome.modification_rounds <= 5);
            println!(
                "seed {seed} {coordination:?}: {} of 19 arrived, {:.1} s (bound {:.1} s), min clearance {:.2} mm",
                p.outcome.arrived,
                p.outcome.coordination_time_s,
                p.outcome.lower_bound_s,
                p.verification.min_clearance_mm
            );
        }
    }
}

/// Bench seed `seed`, planned directly with `params`.
fn bench_plan(seed: u64, params: &CapfParams) -> csa_core::planner::Plan {
    bench_plan_with(seed, Coordination::Direct, params).0
}

/// [`bench_plan`], and every stage the planner told of while making it.
fn bench_plan_observed(seed: u64, params: &CapfParams) -> (csa_core::planner::Plan, Vec<Progress>) {
    let told = std::cell::RefCell::new(Vec::new());
    let (p, _) = bench_plan_told(seed, Coordination::Direct, params, &|p| {
        told.borrow_mut().push(p)
    });
    (p, told.into_inner())
}

/// The latest arrivals (s) the shortening told of on the lattice of
/// `lattice` (s), pass by pass.
fn shortening_passes(told: &[Progress], lattice: f64) -> Vec<f64> {
    told.iter()
        .filter_map(|p| match *p {
            Progress::Shortening {
                lattice_s,
                latest_s,
                ..
            } if lattice_s == lattice => Some(latest_s),
            _ => None,
        })
        .collect()
}

/// An observer only watches: the plan is the same bits, and it is told
/// the stages in their order, the shortening pass by pass from where the
/// fallback left the plan to where it ends.
#[test]
fn an_observed_plan_is_told_each_stage_in_order_and_is_the_same_plan() {
    let seed = 4;
    let params = CapfParams::default();
    let (p, told) = bench_plan_observed(seed, &params);
    assert_eq!(plan_digest(&p), plan_digest(&bench_plan(seed, &params)));
    assert_eq!(told[..2], [Progress::Condition, Progress::Field]);
    assert!(
        matches!(told[2], Progress::Fallback { short } if short > 0 && short <= 19),
        "{:?}",
        told[2]
    );
    assert_eq!(told.last(), Some(&Progress::Verification));
    let passes = shortening_passes(&told, 0.5);
    assert_eq!(passes.len(), told.len() - 4, "{told:?}");
    // Each pass only brings the plan in sooner, and the last told is no
    // sooner than where the plan ends.
    assert!(passes.windows(2).all(|w| w[1] <= w[0]), "{passes:?}");
    let end = p.outcome.coordination_time_s;
    assert!(
        passes[0] > end && *passes.last().unwrap() >= end,
        "{passes:?}, {end} s"
    );
}

/// Bench seed `seed`, planned with `coordination` and `params`, and its
/// targets.
fn bench_plan_with(
    seed: u64,
    coordination: Coordination,
    params: &CapfParams,
) -> (csa_core::planner::Plan, Configuration) {
    bench_plan_told(seed, coordination, params, &|_| {})
}

/// [`bench_plan_with`], the planner telling `observe` its stages.
fn bench_plan_told(
    seed: u64,
    coordination: Coordination,
    params: &CapfParams,
    observe: &dyn Fn(Progress),
) -> (csa_core::planner::Plan, Configuration) {
    let plane = FocalPlane::bench19();
    let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
    let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
    let targets = a.final_configuration();
    let p = plan_observed(&plane, &s.start, &targets, coordination, params, observe).unwrap();
    (p, targets)
}

#[test]
fn two_phase_field_counts_every_robot_it_brings_in() {
    // The second phase starts where the fold stopped, so a robot whose
    // fold the field left short can still reach its target in it: it has
    // arrived, by the field (bench seeds 0, 3, 4 and 5 have such robots;
    // they were once counted short, and the fallback then moved them).
    let params = CapfParams {
        fallback: false,
        straight_finish: false,
        ..CapfParams::default()
    };
    let mut on_target_count = 0;
    for seed in [0, 3, 4, 5] {
        let (p, targets) = bench_plan_with(seed, Coordination::TwoPhase, &params);
        assert!(p.verification.ok, "{:?}", p.verification.violations);
        for (i, r) in p.outcome.robots.iter().enumerate() {
            let end = p.trajectory.robots[i].at(f64::INFINITY);
            let on_target = (end.alpha - targets.angles[i].alpha).abs() < 0.01
                && (end.beta - targets.angles[i].beta).abs() < 0.01;
            on_target_count += usize::from(on_target);
            assert_eq!(r.arrived, on_target, "seed {seed} robot {}", r.robot);
            assert_eq!(r.by_field, on_target, "seed {seed} robot {}", r.robot);
            assert_eq!(r.reason.is_none(), on_target, "seed {seed}: {r:?}");
        }
        assert_eq!(
            p.outcome.arrived,
            p.outcome.robots.iter().filter(|r| r.arrived).count()
        );
    }
    assert!(on_target_count > 0);
}

#[test]
fn without_the_fallback_the_field_alone_is_reported() {
    // With the fallback off the plan is the field's own: the robots it
    // leaves short are named with how far they stopped, the trajectory
    // still verifies, and exactly the robots the field brought in arrive.
    let alone = bench_plan(
        1,
        &CapfParams {
            fallback: false,
            ..CapfParams::default()
        },
    );
    // The fallback continuing from where the field stopped (not from the
    // start), so the robots the field brought in are the same.
    let full = bench_plan(
        1,
        &CapfParams {
            fallback_from_start: false,
            ..CapfParams::default()
        },
    );
    assert!(alone.verification.ok, "{:?}", alone.verification.violations);
    assert_eq!(alone.outcome.fallback_waves, 0);
    assert!(!alone.outcome.complete, "seed 1 needs the fallback");
    assert!(full.outcome.complete);
    for (i, r) in alone.outcome.robots.iter().enumerate() {
        assert_eq!(r.arrived, r.by_field, "robot {}", r.robot);
        assert_eq!(
            r.by_field, full.outcome.robots[i].by_field,
            "robot {}",
            r.robot
        );
        match &r.reason {
            None => assert!(r.arrived),
            Some(why) => assert!(
                why.contains("fallback is off") && why.contains("deg"),
                "{why}"
            ),
        }
    }
    assert_eq!(
        alone.outcome.arrived,
        alone.outcome.robots.iter().filter(|r| r.by_field).count()
    );
}

#[test]
fn when_the_fallback_would_refold_most_robots_it_starts_from_the_start() {
    // Bench seed 37: the field leaves robots short all over the bench, so
    // the fallback's clusters hold at least half the robots. Planned from
    // the start configuration (the field's motion dropped), the
    // coordination is shorter than folding everything away again from
    // where the field stopped (29.0 s against 69.0 s). Not on every seed:
    // on 200 bench scenarios from the start was sooner in 96 and later
    // in 55, seed 12 among those (`docs/algorithm.md`).
    let restart = bench_plan(37, &CapfParams::default());
    let resumed = bench_plan(
        37,
        &CapfParams {
            fallback_from_start: false,
            ..CapfParams::default()
        },
    );
    for p in [&restart, &resumed] {
        assert!(p.outcome.complete, "{:?}", p.verification.violations);
        assert!(p.outcome.fallback_waves > 0);
    }
    assert!(restart.outcome.fallback_from_start);
    assert!(!resumed.outcome.fallback_from_start);
    // Both say what the field alone did.
    assert!(resumed.outcome.robots.iter().any(|r| r.by_field));
    for (a, b) in restart.outcome.robots.iter().zip(&resumed.outcome.robots) {
        assert_eq!(a.by_field, b.by_field, "robot {}", a.robot);
    }
    assert!(
        restart.outcome.coordination_time_s < resumed.outcome.coordination_time_s,
        "from the start {} s, from the field {} s",
        restart.outcome.coordination_time_s,
        resumed.outcome.coordination_time_s
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let plane = FocalPlane::bench19();
    let folded = Configuration::folded(19);
    let params = CapfParams {
        safety_mm: 8.0,
        ..CapfParams::default()
    };
    assert!(matches!(
        plan(&plane, &folded, &folded, Coordination::Direct, &params),
        Err(PlanError::Parameter(m)) if m.contains("smaller than the envelope")
    ));
    let nan = CapfParams {
        l1: f64::NAN,
        ..CapfParams::default()
    };
    assert!(matches!(
        plan(&plane, &folded, &folded, Coordination::Direct, &nan),
        Err(PlanError::Parameter(_))
    ));
    let mut bad = folded.clone();
    bad.angles[3] = JointAngles::new(400.0, 0.0);
    assert!(matches!(
        plan(
            &plane,
            &bad,
            &folded,
            Coordination::Direct,
            &CapfParams::default()
        ),
        Err(PlanError::Angles { robot: 4, .. })
    ));
    let mut colliding = folded.clone();
    colliding.angles[0] = JointAngles::new(0.0, 0.0);
    colliding.angles[1] = JointAngles::new(180.0, 0.0);
    assert!(matches!(
        plan(
            &plane,
            &folded,
            &colliding,
            Coordination::Direct,
            &CapfParams::default()
        ),
        Err(PlanError::Collides { .. })
    ));
}

/// The paper's file, read back, is the plan sampled at the temporal step;
/// that version is verified too (a coarser step could cut a corner).
#[test]
fn paper_file_of_a_plan_reads_back_and_verifies() {
    let plane = FocalPlane::bench19();
    let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, 1)).unwrap();
    let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
    let p = plan(
        &plane,
        &s.start,
        &a.final_configuration(),
        Coordination::Direct,
        &CapfParams::default(),
    )
    .unwrap();
    let start: Vec<_> = plane
        .robots
        .iter()
        .zip(&s.start.angles)
        .map(|(r, &a)| (r.id, a))
        .collect();
    let text = p.trajectory.to_paper_yaml(&start, 0.25);
    let (back, starts) = csa_core::trajectory::Trajectory::from_paper_yaml(&text).unwrap();
    assert_eq!(starts, start);
    let resampled = p.trajectory.resampled(0.25);
    for (r, q) in back.robots.iter().zip(&resampled.robots) {
        for k in 0..q.alpha.points.len() {
            let t = q.alpha.points[k].0;
            assert!((r.alpha.at(t) - q.alpha.at(t)).abs() < 1e-6);
            assert!((r.beta.at(t) - q.beta.at(t)).abs() < 1e-6);
        }
    }
    let report = verify(&plane, &s.start, &back, &VerifyOptions::default());
    println!(
        "paper file at 0.25 s: ok {}, min clearance {:.3} mm",
        report.ok, report.min_clearance_mm
    );
    assert!(
        report
            .violations
            .iter()
            .all(|v| !matches!(v, csa_core::verify::Violation::Speed { .. }))
    );
}

/// A plan's digest: every path point, rounded to a micro-degree and a
/// microsecond (FNV-1a).
fn plan_digest(p: &csa_core::planner::Plan) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: f64| {
        for b in ((x * 1e6).round() as i64).to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for r in &p.trajectory.robots {
        for path in [&r.alpha, &r.beta] {
            for &(t, a) in &path.points {
                eat(t);
                eat(a);
            }
        }
    }
    h
}

/// Same seed, same plan: the digest is fixed, so the Node run of these
/// tests checks that Wasm plans exactly what the native build plans (a
/// change to the planner changes the digest: update it from the native run).
#[test]
fn same_seed_same_plan_everywhere() {
    let plane = FocalPlane::new(&Layout::hex(7, 22.4), RobotGeometry::paper_bench());
    let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, 8)).unwrap();
    let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
    let targets = a.final_configuration();
    let params = CapfParams::default();
    let p = plan(&plane, &s.start, &targets, Coordination::Direct, &params).unwrap();
    let q = plan(&plane, &s.start, &targets, Coordination::Direct, &params).unwrap();
    assert_eq!(plan_digest(&p), plan_digest(&q));
    println!(
        "digest {:#x}, complete {}, by field {}",
        plan_digest(&p),
        p.outcome.complete,
        p.outcome.robots.iter().filter(|r| r.by_field).count()
    );
    assert_eq!(plan_digest(&p), EXPECTED_HEX7_SEED_8);
}

const EXPECTED_HEX7_SEED_8: u64 = 0xabbc_071f_5a5a_c028;

/// A plan the coarse lattice's shortening leaves late is shortened again
/// on the fine lattice, and the sooner plan kept, on planes of at least
/// `fine_shortening_from` robots: bench seed 4 ends at 34.75 s on the
/// coarse lattice alone (1.49 times its lower bound of 23.26 s, the
/// default on a plane of 19), 25.25 s with the fine one too. (Seed 1,
/// at 1.297 times, is not late enough to be shortened again.)
#[test]
fn a_late_plan_is_shortened_again_on_the_fine_lattice() {
    let seed = 4;
    let coarse = bench_plan(seed, &CapfParams::default());
    let params = CapfParams {
        fine_shortening_from: 0,
        ..CapfParams::default()
    };
    let (both, told) = bench_plan_observed(seed, &params);
    // The fine shortening starts again from where the fallback left the
    // plan, after the coarse one.
    let (on_coarse, on_fine) = (
        shortening_passes(&told, 0.5),
        shortening_passes(&told, 0.25),
    );
    assert!(
        !on_coarse.is_empty() && on_fine.first() == on_coarse.first(),
        "{told:?}"
    );
    for p in [&coarse, &both] {
        assert!(p.outcome.complete && p.verification.ok);
    }
    let (c, b) = (
        coarse.outcome.coordination_time_s,
        both.outcome.coordination_time_s,
    );
    assert!(c > 34.0 && b < 26.0, "{c} s, {b} s");
}

#[test]
fn the_robot_folding_across_is_the_one_least_in_the_way() {
    // Bench seed 0: where nobody is free to retract from the targets, the
    // first robot able to fold across its neighbours' arms (robot 1, the
    // centre) swung its first arm from 220 to 62 degrees round them, and
    // the plan took 38.7 s; a robot that folds across with less of a
    // detour brings it to 29.8 s (lower bound 18.4 s).
    let p = bench_plan(0, &CapfParams::default());
    assert!(p.outcome.complete && p.verification.ok);
    assert!(
        p.outcome.coordination_time_s < 32.0,
        "{} s",
        p.outcome.coordination_time_s
    );
}

/// The shortening only shortens: on bench scenarios the plan ends no
/// later than without it and every robot arrives by the time it ended
/// (a robot making room for a lead may come later than it did, but
/// before the leader did), the plan still verifies, and the bench's seeds
/// 1 and 5 (their fallback folds robots whose way is clear by then) gain.
#[test]
fn shortening_never_delays_the_plan_and_keeps_it_safe() {
    let without = CapfParams {
        straight_finish: false,
        ..CapfParams::default()
    };
    let mut gained = 0.0;
    for seed in [1, 5] {
        let (a, b) = (
            bench_plan(seed, &without),
            bench_plan(seed, &CapfParams::default()),
        );
        assert!(a.outcome.complete && b.outcome.complete, "seed {seed}");
        assert!(b.verification.ok);
        let ended = a.outcome.coordination_time_s;
        assert!(b.outcome.coordination_time_s <= ended + 1e-9, "seed {seed}");
        for y in &b.outcome.robots {
            assert!(y.arrival_s <= ended + 1e-9, "seed {seed} robot {}", y.robot);
        }
        gained += a.outcome.coordination_time_s - b.outcome.coordination_time_s;
        println!(
            "seed {seed}: {:.2} s -> {:.2} s",
            a.outcome.coordination_time_s, b.outcome.coordination_time_s
        );
    }
    assert!(gained > 1.0, "{gained} s");
}

/// Detours for the neighbours of the last robots to arrive, once theirs
/// are done: a neighbour's detour can clear the way (bench seed 161,
/// 38.2 s with the late robots' detours alone, lower bound 26.8 s), and
/// taken only after the late robots' own it cannot take the room those
/// would have found (bench seed 128: 23.2 s either way, 33.7 s with the
/// neighbours' detours from the first pass).
#[test]
fn neighbours_detour_after_the_last_to_arrive_and_never_before() {
    complete_within(&[(161, 30.0), (128, 25.0)]);
}

/// Where its neighbours' paths leave the latest robot no sooner way, it
/// leads: they make room for it, and a neighbour that cannot may lead in
/// turn (bench seeds 18 and 69: 30.4 s and 33.0 s before the lead, 17.3 s
/// and 19.8 s with it; seed 95: 34.7 s with the lead, 26.8 s once a
/// neighbour making room may lead in turn; `docs/algorithm.md`).
#[test]
fn the_latest_robot_leads_and_its_neighbours_make_room() {
    complete_within(&[(18, 25.0), (69, 25.0), (95, 30.0)]);
}

/// Where the latest robot cannot lead (a neighbour in its way finds no
/// room to make), a robot in its way leads first, and then the latest
/// finds its way (bench seeds 46 and 139: 36.75 s and 30.0 s without,
/// 23.35 s and 21.48 s with it).
#[test]
fn a_robot_in_the_latest_robots_way_leads_in_turn() {
    complete_within(&[(46, 25.0), (139, 23.0)]);
}

/// Where no lead blind to the robots in its way is found, the latest
/// robot's path sees them for its first seconds, and the room it asks for
/// comes later (bench seeds 144, 199 and 61: 28.75 s, 34.5 s and 35.5 s
/// blind, 19.5 s, 24.39 s and 27.0 s seeing them; `docs/algorithm.md`).
#[test]
fn a_leader_sees_the_robots_in_its_way_for_a_while() {
    complete_within(&[(144, 22.0), (199, 27.0), (61, 30.0)]);
}

/// A robot making room that leads in turn sees the robots in its way for
/// its first seconds too (bench seeds 194, 14 and 142: 48.75 s, 37.73 s
/// and 28.5 s blind, 34.25 s, 26.5 s and 23.0 s seeing them;
/// `docs/algorithm.md`).
#[test]
fn a_robot_leading_in_turn_sees_the_robots_in_its_way_too() {
    complete_within(&[(194, 40.0), (14, 30.0), (142, 26.0)]);
}

/// Where the latest robot's target interlocks with a neighbour's, it
/// stops short and lets that one in first (`shortcut::lead`; bench seeds
/// 12, 63 and 125: 27.5 s, 27.5 s and 31.5 s leading straight in or not
/// at all, 24.32 s, 23.64 s and 26.12 s stopping short;
/// `docs/algorithm.md`).
#[test]
fn a_leader_whose_target_interlocks_stops_short_first() {
    complete_within(&[(12, 26.0), (63, 25.5), (125, 29.0)]);
}

/// Each bench seed's plan is complete, verified and coordinated within its
/// time (s).
fn complete_within(seeds: &[(u64, f64)]) {
    for &(seed, within_s) in seeds {
        let p = bench_plan(seed, &CapfParams::default());
        assert!(p.outcome.complete && p.verification.ok, "seed {seed}");
        let t = p.outcome.coordination_time_s;
        println!(
            "seed {seed}: {t:.2} s, lower bound {:.2} s",
            p.outcome.lower_bound_s
        );
        assert!(t < within_s, "seed {seed}: {t} s");
    }
}
