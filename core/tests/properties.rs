//! Property tests over many seeded random draws. Seeded ChaCha rather than a
//! property-testing framework: the same draws run natively and in Node, and a
//! failure names the seed and the values.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::collision::{point_segment_distance, segment_distance};
use csa_core::{Branch, IkError, JointAngles, RobotGeometry, Segment};
use glam::DVec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A point uniformly distributed in the annulus r_min..r_max around `base`.
fn point_in_annulus(rng: &mut ChaCha8Rng, base: DVec2, r_min: f64, r_max: f64) -> DVec2 {
    let angle = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let r = rng.random_range(r_min * r_min..r_max * r_max).sqrt();
    base + r * DVec2::new(angle.cos(), angle.sin())
}

fn round_trip(geometry: &RobotGeometry, seed: u64, draws: usize) -> usize {
    let mut rng = rng(seed);
    let base = DVec2::new(
        rng.random_range(-100.0..100.0),
        rng.random_range(-100.0..100.0),
    );
    let mut solved = 0;
    for _ in 0..draws {
        let p = point_in_annulus(
            &mut rng,
            base,
            geometry.min_reach_mm(),
            geometry.max_reach_mm(),
        );
        for branch in Branch::ALL {
            match geometry.inverse(base, p, branch) {
                Ok(angles) => {
                    assert!(geometry.in_joint_ranges(angles), "{angles:?}");
                    let back = geometry.fibre(base, angles);
                    assert!(
                        back.distance(p) < 1e-9,
                        "seed {seed}: {branch:?} {p} -> {angles:?} -> {back}"
                    );
                    solved += 1;
                }
                Err(IkError::OutsideJointRange { .. }) => {}
                Err(e) => panic!("seed {seed}: {p} inside the annulus but {e}"),
            }
        }
    }
    solved
}

#[test]
fn bench_round_trip_both_branches_over_the_annulus() {
    let g = RobotGeometry::paper_bench();
    // Full-turn joints: both branches always solve.
    assert_eq!(round_trip(&g, 1, 2000), 4000);
}

#[test]
fn sdss_v_round_trip_over_the_annulus() {
    let g = RobotGeometry::sdss_v();
    let solved = round_trip(&g, 2, 2000);
    // Beta 0..180 keeps one branch nearly everywhere.
    assert!((1990..=2010).contains(&solved), "{solved}");
}

#[test]
fn branches_differ_and_forward_then_inverse_recovers_the_angles() {
    let g = RobotGeometry::paper_bench();
    let mut rng = rng(3);
    for _ in 0..2000 {
        let angles = JointAngles::new(rng.random_range(0.0..360.0), rng.random_range(1.0..359.0));
        let p = g.fibre(DVec2::ZERO, angles);
        let branch = if angles.beta <= 180.0 {
            Branch::Left
        } else {
            Branch::Right
        };
        let back = g.inverse(DVec2::ZERO, p, branch).unwrap();
        let wrap = |d: f64| (d + 180.0).rem_euclid(360.0) - 180.0;
        assert!(
            wrap(back.alpha - angles.alpha).abs() < 1e-7,
            "{angles:?} {back:?}"
        );
        assert!(
            wrap(back.beta - angles.beta).abs() < 1e-7,
            "{angles:?} {back:?}"
        );
    }
}

#[test]
fn boundary_points_are_reachable() {
    let g = RobotGeometry::paper_bench();
    for angles in [JointAngles::new(33.0, 0.0), JointAngles::new(250.0, 180.0)] {
        let p = g.fibre(DVec2::ZERO, angles);
        for branch in Branch::ALL {
            let back = g.inverse(DVec2::ZERO, p, branch).unwrap();
            assert!(g.fibre(DVec2::ZERO, back).distance(p) < 1e-7);
        }
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    for g in [RobotGeometry::paper_bench(), RobotGeometry::sdss_v()] {
        let mut rng = rng(4);
        for _ in 0..500 {
            let a = JointAngles::new(rng.random_range(0.0..360.0), rng.random_range(0.0..360.0));
            let j = g.jacobian(a);
            let h = 1e-6;
            let fd = |da: f64, db: f64| {
                (g.fibre(DVec2::ZERO, JointAngles::new(a.alpha + da, a.beta + db))
                    - g.fibre(DVec2::ZERO, JointAngles::new(a.alpha - da, a.beta - db)))
                    / (2.0 * h)
            };
            assert!((fd(h, 0.0) - j.x_axis).length() < 1e-6);
            assert!((fd(0.0, h) - j.y_axis).length() < 1e-6);
        }
    }
}

/// Brute force: the least distance between 400 points along each segment.
fn sampled_distance(s: Segment, t: Segment) -> f64 {
    let n = 400;
    let mut best = f64::INFINITY;
    for i in 0..=n {
        let p = s.a.lerp(s.b, i as f64 / n as f64);
        for k in 0..=n {
            best = best.min(p.distance(t.a.lerp(t.b, k as f64 / n as f64)));
        }
    }
    best
}

#[test]
fn segment_distance_against_brute_force_sampling() {
    let mut rng = rng(5);
    let point = |rng: &mut ChaCha8Rng| {
        DVec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0))
    };
    for _ in 0..200 {
        let s = Segment::new(point(&mut rng), point(&mut rng));
        let t = Segment::new(point(&mut rng), point(&mut rng));
        let exact = segment_distance(s, t);
        let sampled = sampled_distance(s, t);
        // Sampling can only overestimate; by at most half a sample step on each.
        let step = (s.a.distance(s.b) + t.a.distance(t.b)) / 400.0;
        assert!(exact <= sampled + 1e-12, "{s:?} {t:?}: {exact} > {sampled}");
        assert!(sampled - exact <= step, "{s:?} {t:?}: {exact} vs {sampled}");
        assert_eq!(exact, segment_distance(t, s));
        assert!(exact <= point_segment_distance(s.a, t) + 1e-12);
    }
}
