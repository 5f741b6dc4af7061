//! Assignments on real focal planes: every final configuration collision
//! free, every assigned fibre on its target, the strategies comparable.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::assignment::{AssignmentError, AssignmentOptions, Park, Strategy, assign};
use csa_core::{
    Configuration, Distribution, FocalPlane, JointAngles, Layout, ReachOptions, RobotGeometry,
    Scenario, ScenarioSpec, SiteKind, StartKind, Target,
};
use glam::DVec2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn random_targets(n: usize, r_max: f64, seed: u64) -> Vec<Target> {
    let d = Distribution::Uniform { r_max_mm: r_max };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|k| Target::at(k as u64, d.sample(&mut rng)))
        .collect()
}

fn planes() -> Vec<FocalPlane> {
    let with_obstacles = Layout::hex(61, 22.4)
        .with_kind(&[9, 30], SiteKind::Fiducial)
        .unwrap()
        .with_kind(&[5, 44], SiteKind::Disabled)
        .unwrap();
    vec![
        FocalPlane::bench19(),
        FocalPlane::new(&Layout::bench19(), RobotGeometry::sdss_v()),
        FocalPlane::new(&with_obstacles, RobotGeometry::paper_bench()),
        FocalPlane::new(&with_obstacles, RobotGeometry::sdss_v()),
    ]
}

#[test]
fn every_final_configuration_is_collision_free_and_on_target() {
    for (p, plane) in planes().iter().enumerate() {
        let radius = csa_core::scenario::plane_radius_mm(plane) + 10.0;
        for seed in 0..12u64 {
            let targets = random_targets(plane.len() * 2, radius, seed * 7 + p as u64);
            for strategy in Strategy::ALL {
                for park in [Park::Fold, Park::Stay] {
                    let options = AssignmentOptions {
                        strategy,
                        park,
                        ..AssignmentOptions::default()
                    };
                    let start = Configuration::folded(plane.len());
                    let a = assign(plane, &start, &targets, &options).unwrap();
                    let config = a.final_configuration();
                    let collisions = plane.collisions(&config);
                    assert!(
                        collisions.is_empty(),
                        "plane {p} seed {seed} {strategy:?}: {:?}",
                        collisions
                            .iter()
                            .map(|c| plane.describe(*c))
                            .collect::<Vec<_>>()
                    );
                    let mut used = vec![false; targets.len()];
                    for (i, r) in a.robots.iter().enumerate() {
                        let Some(t) = r.target else { continue };
                        assert!(plane.robots[i].enabled, "a disabled robot got a target");
                        assert!(!used[t], "target {t} assigned twice");
                        used[t] = true;
                        let fibre = plane.pose(i, r.angles).fibre;
                        assert!(fibre.distance(targets[t].pos) < 1e-9);
                        assert!(plane.geometry.in_joint_ranges(r.angles));
                        for &k in plane.adjacent(i) {
                            if a.robots[k].target.is_some() {
                                let other = plane.pose(k, a.robots[k].angles).fibre;
                                assert!(fibre.distance(other) >= options.envelope_mm - 1e-9);
                            }
                        }
                    }
                    for (i, robot) in plane.robots.iter().enumerate() {
                        if !robot.enabled {
                            assert_eq!(a.robots[i].angles, start.angles[i], "disabled robots stay");
                        }
                    }
                    assert_eq!(
                        a.assigned,
                        a.robots.iter().filter(|r| r.target.is_some()).count()
                    );
                }
            }
        }
    }
}

#[test]
fn optimal_assigns_at_least_as_many_as_the_heuristics() {
    let plane = FocalPlane::new(&Layout::hex(127, 22.4), RobotGeometry::paper_bench());
    let radius = csa_core::scenario::plane_radius_mm(&plane);
    let start = Configuration::folded(plane.len());
    for seed in 0..5 {
        let targets = random_targets(plane.len(), radius, 100 + seed);
        let options = |strategy| AssignmentOptions {
            strategy,
            envelope_mm: 0.0,
            ..AssignmentOptions::default()
        };
        let optimal = assign(&plane, &start, &targets, &options(Strategy::Optimal)).unwrap();
        for strategy in [Strategy::Nearest, Strategy::MaxDistribution] {
            let other = assign(&plane, &start, &targets, &options(strategy)).unwrap();
            // The greedy strategies lose many more targets than repair does.
            assert!(
                optimal.assigned >= other.assigned,
                "seed {seed} {strategy:?}: {} < {}",
                optimal.assigned,
                other.assigned
            );
        }
    }
}

#[test]
fn scenario_targets_admit_a_complete_assignment() {
    let (mut runs, mut complete, mut targets, mut lost) = (0, 0, 0, 0);
    for plane in planes() {
        for seed in 0..5 {
            for spec in [
                ScenarioSpec::uniform(&plane, seed),
                ScenarioSpec::normal(&plane, seed),
            ] {
                let s = Scenario::generate(&plane, &spec).unwrap();
                let working = plane.robots.iter().filter(|r| r.enabled).count();
                assert_eq!(s.targets.len(), working);
                assert!(plane.collisions(&s.start).is_empty());
                let a =
                    assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
                // The matching finds a full assignment; repair may give up a
                // target when no conflict-free full assignment is found.
                assert_eq!(a.assigned + a.given_up.len(), working, "seed {seed}");
                assert!(a.unreachable.is_empty());
                runs += 1;
                complete += usize::from(a.assigned == working);
                targets += working;
                lost += working - a.assigned;
            }
        }
    }
    // Measured (`cargo test -p csa-core --test assignment -- --nocapture`):
    // 34 of these 40 end complete, 6 targets lost of 1520; the planes with
    // fiducials and disabled robots are the tight ones.
    println!("{complete} of {runs} scenarios complete, {lost} of {targets} targets lost");
    assert!(complete * 10 >= runs * 8, "{complete} of {runs} complete");
    assert!(lost * 100 <= targets, "{lost} of {targets} targets lost");
}

#[test]
fn a_lone_robot_gets_scenarios_over_its_reach() {
    // One robot at the origin: the paper's disc through the outermost
    // bases has no radius, so its targets are drawn over its reach.
    let plane = FocalPlane::new(&Layout::hex(1, 22.4), RobotGeometry::paper_bench());
    let reach = plane.geometry.max_reach_mm();
    for seed in 0..20 {
        for spec in [
            ScenarioSpec::uniform(&plane, seed),
            ScenarioSpec::normal(&plane, seed),
        ] {
            let s = Scenario::generate(&plane, &spec).unwrap();
            assert_eq!(s.targets.len(), 1);
            assert!(s.targets[0].pos.length() <= reach + 1e-9);
            let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
            assert_eq!(a.assigned, 1, "seed {seed}");
        }
    }
}

#[test]
fn disabled_far_side_constraint_and_orphans() {
    let layout = Layout::bench19()
        .with_kind(&[1], SiteKind::Disabled)
        .unwrap();
    let plane = FocalPlane::new(&layout, RobotGeometry::paper_bench());
    let start = Configuration::folded(plane.len());
    // Right beside the disabled centre robot, on the side of robot 2 (+x).
    let near_centre = Target::at(1, DVec2::new(9.0, 0.5));
    // Reachable by robot 2 only; closer to robot 2's base than the centre's.
    let targets = vec![near_centre, Target::at(2, DVec2::new(14.0, 0.0))];
    let free = assign(&plane, &start, &targets, &AssignmentOptions::default()).unwrap();
    let constrained = AssignmentOptions {
        reach: ReachOptions {
            disabled_far_side: true,
        },
        envelope_mm: 0.0,
        ..AssignmentOptions::default()
    };
    let c = assign(&plane, &start, &targets, &constrained).unwrap();
    assert!(c.orphans.contains(&0), "{:?}", c.orphans);
    assert!(!free.orphans.contains(&0) || free.unreachable.contains(&0));
    assert!(c.robots.iter().all(|r| r.target != Some(0)));
}

#[test]
fn bad_input_is_a_typed_error() {
    let plane = FocalPlane::bench19();
    let options = AssignmentOptions::default();
    let targets = vec![Target::at(1, DVec2::new(10.0, 0.0))];
    assert!(matches!(
        assign(&plane, &Configuration::folded(3), &targets, &options),
        Err(AssignmentError::ConfigurationLength {
            expected: 19,
            found: 3
        })
    ));
    let mut start = Configuration::folded(19);
    start.angles[4] = JointAngles::new(f64::NAN, 0.0);
    assert!(matches!(
        assign(&plane, &start, &targets, &options),
        Err(AssignmentError::BadStart { robot: 5, .. })
    ));
    let mut start = Configuration::folded(19);
    start.angles[0] = JointAngles::new(0.0, 0.0);
    start.angles[1] = JointAngles::new(180.0, 0.0);
    assert!(matches!(
        assign(&plane, &start, &targets, &options),
        Err(AssignmentError::StartCollides(ref s)) if s.contains("robots 1 and 2")
    ));
    let bad = vec![Target::at(9, DVec2::new(f64::NAN, 0.0))];
    assert!(matches!(
        assign(&plane, &Configuration::folded(19), &bad, &options),
        Err(AssignmentError::BadTarget { id: 9 })
    ));
}

#[test]
fn same_seed_same_scenario_everywhere() {
    let plane = FocalPlane::bench19();
    let spec = ScenarioSpec::uniform(&plane, 42);
    let a = Scenario::generate(&plane, &spec).unwrap();
    let b = Scenario::generate(&plane, &spec).unwrap();
    assert_eq!(a, b);
    let folded = ScenarioSpec {
        start: StartKind::Folded,
        ..spec
    };
    assert_ne!(
        Scenario::generate(&plane, &folded).unwrap().fingerprint(),
        a.fingerprint()
    );
    // The same digest natively and in Node: the sampling uses libm.
    println!(
        "fingerprint {:#x} draws {} rejected {}",
        a.fingerprint(),
        a.draws,
        a.rejected_draws
    );
    assert_eq!(a.fingerprint(), EXPECTED_BENCH_SEED_42);
}

const EXPECTED_BENCH_SEED_42: u64 = 0xcdbe_1e78_1651_fc37;
