//! The verifier catches collisions, joint-range and speed breaches with the
//! right robots and times, and never misses a collision that dense sampling
//! finds.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::verify::Joint;
use csa_core::{
    Configuration, FocalPlane, JointAngles, JointPath, Layout, RobotGeometry, RobotTrajectory,
    SiteKind, Trajectory, VerifyOptions, Violation, verify,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn line(points: &[(f64, f64)]) -> JointPath {
    JointPath {
        points: points.to_vec(),
    }
}

fn robot(id: u32, alpha: &[(f64, f64)], beta: &[(f64, f64)]) -> RobotTrajectory {
    RobotTrajectory {
        robot: id,
        alpha: line(alpha),
        beta: line(beta),
    }
}

/// Robots 1 (centre) and 2 (+x) unfold towards each other at 12 deg/s.
fn head_on() -> Trajectory {
    Trajectory {
        robots: vec![
            robot(1, &[(0.0, 0.0)], &[(0.0, 180.0), (15.0, 0.0)]),
            robot(
                2,
                &[(0.0, 0.0), (15.0, 180.0)],
                &[(0.0, 180.0), (15.0, 0.0)],
            ),
        ],
    }
}

/// The first time (s) at which the pair overlaps, by sampling every `dt_s`.
fn first_overlap_by_sampling(
    plane: &FocalPlane,
    t: &Trajectory,
    a: usize,
    b: usize,
    dt_s: f64,
) -> Option<f64> {
    let start = Configuration::folded(plane.len());
    let at = |i: usize, s: f64| {
        t.robots
            .iter()
            .find(|r| r.robot == plane.robots[i].id)
            .map_or(start.angles[i], |r| r.at(s))
    };
    let steps = (t.duration_s() / dt_s).ceil() as usize;
    (0..=steps).map(|k| k as f64 * dt_s).find(|&s| {
        plane
            .capsule(a, at(a, s))
            .clearance(&plane.capsule(b, at(b, s)))
            < 0.0
    })
}

#[test]
fn catches_a_collision_with_the_robots_and_the_time() {
    let plane = FocalPlane::bench19();
    let start = Configuration::folded(19);
    let t = head_on();
    let report = verify(&plane, &start, &t, &VerifyOptions::default());
    assert!(!report.ok);
    let expected = first_overlap_by_sampling(&plane, &t, 0, 1, 0.001).expect("they do collide");
    let collisions: Vec<&Violation> = report
        .violations
        .iter()
        .filter(|v| matches!(v, Violation::Collision { .. }))
        .collect();
    assert_eq!(collisions.len(), 1, "{:?}", report.violations);
    let Violation::Collision {
        a,
        b,
        t_s,
        clearance_mm,
    } = *collisions[0]
    else {
        unreachable!()
    };
    assert_eq!((a, b), (1, 2));
    assert!(clearance_mm < 0.0);
    // Found within one step of the first overlap (arms move < 0.05 mm between
    // checks near contact: well under 10 ms at these speeds).
    assert!((t_s - expected).abs() < 0.01, "{t_s} vs {expected}");
    assert!(report.min_clearance_mm < 0.0);
    assert_eq!(
        report.min_clearance_between.as_deref(),
        Some("robots 1 and 2")
    );
}

#[test]
fn a_safe_motion_passes_with_its_clearance() {
    let plane = FocalPlane::bench19();
    let start = Configuration::folded(19);
    // The centre robot turns its folded arm a quarter turn.
    let t = Trajectory {
        robots: vec![robot(1, &[(0.0, 0.0), (7.5, 90.0)], &[(0.0, 180.0)])],
    };
    let report = verify(&plane, &start, &t, &VerifyOptions::default());
    assert!(report.ok, "{:?}", report.violations);
    // Folded neighbours in a row leave 3.4 mm, and that stays the minimum.
    assert!(
        (report.min_clearance_mm - 3.4).abs() < 1e-6,
        "{}",
        report.min_clearance_mm
    );
    assert_eq!(report.duration_s, 7.5);
}

#[test]
fn catches_joint_range_and_speed_breaches() {
    let plane = FocalPlane::new(&Layout::bench19(), RobotGeometry::sdss_v());
    let start = Configuration::folded(19);
    let t = Trajectory {
        robots: vec![
            // Beta past its 180 degree stop at 2 s.
            robot(
                3,
                &[(0.0, 0.0)],
                &[(0.0, 180.0), (1.0, 175.0), (2.0, 185.0)],
            ),
            // Alpha at 90 deg/s from 4 s, where SDSS-V robots do 12.
            robot(5, &[(0.0, 0.0), (4.0, 0.0), (5.0, 90.0)], &[(0.0, 180.0)]),
        ],
    };
    let report = verify(&plane, &start, &t, &VerifyOptions::default());
    assert!(report.violations.contains(&Violation::JointRange {
        robot: 3,
        joint: Joint::Beta,
        t_s: 2.0,
        deg: 185.0
    }));
    assert!(report.violations.contains(&Violation::Speed {
        robot: 5,
        joint: Joint::Alpha,
        t_s: 4.0,
        dps: 90.0,
        max_dps: 12.0
    }));
}

#[test]
fn unknown_robots_bad_starts_and_disabled_robots() {
    let layout = Layout::bench19()
        .with_kind(&[4], SiteKind::Disabled)
        .unwrap();
    let plane = FocalPlane::new(&layout, RobotGeometry::paper_bench());
    let start = Configuration::folded(19);
    let t = Trajectory {
        robots: vec![
            robot(99, &[(0.0, 0.0)], &[(0.0, 180.0)]),
            robot(4, &[(0.0, 0.0), (1.0, 5.0)], &[(0.0, 180.0)]),
            robot(6, &[(0.0, 10.0)], &[(0.0, 180.0)]),
            robot(7, &[(0.0, 0.0), (0.0, 1.0)], &[(0.0, 180.0)]),
        ],
    };
    let v = verify(&plane, &start, &t, &VerifyOptions::default()).violations;
    assert!(v.contains(&Violation::UnknownRobot { robot: 99 }));
    assert!(v.contains(&Violation::DisabledMoves { robot: 4 }));
    assert!(v.iter().any(|x| matches!(
        x,
        Violation::StartMismatch {
            robot: 6,
            joint: Joint::Alpha,
            ..
        }
    )));
    assert!(
        v.iter()
            .any(|x| matches!(x, Violation::BadPath { robot: 7, .. }))
    );
}

#[test]
fn fiducial_contact_is_found() {
    let layout = Layout::bench19()
        .with_kind(&[2], SiteKind::Fiducial)
        .unwrap();
    let plane = FocalPlane::new(&layout, RobotGeometry::paper_bench());
    let start = Configuration::folded(plane.len());
    let t = Trajectory {
        robots: vec![robot(1, &[(0.0, 0.0)], &[(0.0, 180.0), (15.0, 0.0)])],
    };
    let v = verify(&plane, &start, &t, &VerifyOptions::default()).violations;
    assert!(
        v.iter().any(|x| matches!(
            x,
            Violation::Fiducial {
                robot: 1,
                fiducial: 2,
                ..
            }
        )),
        "{v:?}"
    );
}

#[test]
fn never_misses_what_dense_sampling_finds() {
    let plane = FocalPlane::new(&Layout::hex(7, 22.4), RobotGeometry::paper_bench());
    let start = Configuration::folded(7);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut caught, mut clean) = (0, 0);
    for trial in 0..30 {
        // About half the robots drive both joints to random angles at or
        // below full speed.
        let mut robots: Vec<RobotTrajectory> = Vec::new();
        for id in 1..=7u32 {
            if rng.random_bool(0.5) {
                let (a, b) = (rng.random_range(0.0..360.0), rng.random_range(0.0..360.0));
                let ta = (a / 12.0f64).max(0.5);
                let tb = ((b - 180.0f64).abs() / 12.0).max(0.5);
                robots.push(robot(id, &[(0.0, 0.0), (ta, a)], &[(0.0, 180.0), (tb, b)]));
            }
        }
        let t = Trajectory { robots };
        let report = verify(&plane, &start, &t, &VerifyOptions::default());
        for &(a, b) in plane.robot_pairs() {
            let sampled = first_overlap_by_sampling(&plane, &t, a, b, 0.005);
            let found = report.violations.iter().any(|v| {
                matches!(v, Violation::Collision { a: x, b: y, .. }
                    if (*x, *y) == (plane.robots[a].id, plane.robots[b].id))
            });
            if sampled.is_some() {
                assert!(
                    found,
                    "trial {trial}: robots {a} {b} overlap at {sampled:?}, not reported"
                );
                caught += 1;
            } else if !found {
                clean += 1;
            }
        }
    }
    // Both kinds must occur for the test to mean something.
    assert!(caught > 10 && clean > 10, "{caught} caught, {clean} clean");
}

#[test]
fn report_serialises() {
    let plane = FocalPlane::bench19();
    let report = verify(
        &plane,
        &Configuration::folded(19),
        &head_on(),
        &VerifyOptions::default(),
    );
    let json = serde_json::to_string(&report).unwrap();
    assert!(json.contains(r#""kind":"collision""#), "{json}");
    let _ = JointAngles::FOLDED;
}
