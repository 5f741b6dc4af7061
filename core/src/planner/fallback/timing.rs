//! When a fallback move may start: as early as the robots around it allow,
//! judged on their scheduled paths in time rather than on whole sweeps.
//!
//! The sweep rule ([`super::sweep`]) lets a move start only once every
//! earlier move of a neighbour whose sweep it meets has ended. That is safe
//! whatever the timing, and wasteful: a robot that moves into the room a
//! neighbour leaves waits for the neighbour's whole move, though the room
//! it needs is often free seconds earlier. Here a start before the sweep
//! rule's is taken when, against each neighbour still in such a move, the
//! two capsules keep [`CLEAR_MM`] at every sampled instant from the start
//! on (both paths as scheduled, each robot standing at its end afterwards).
//! The samples are conservative advancement, as in [`crate::verify()`]: the
//! next instant is where the clearance could first have fallen by half
//! that margin at both robots' top arm-point speed, so between samples the
//! capsules keep at least half of it.

use crate::focal_plane::FocalPlane;
use crate::planner::sampling::{Mover, keeps_margin};
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

/// Clearance kept at every sample (mm): the grid search's margin.
pub(super) const CLEAR_MM: f64 = 0.1;

/// Earlier starts tried per move, at most (the earliest that passes wins).
const CANDIDATES: usize = 48;

/// Spacing of the regular candidate starts between the robot's own last
/// move and the sweep rule's start (s).
const CANDIDATE_STEP_S: f64 = 0.5;

/// Robot `i`'s move through `cells` from `from` (where its path stands)
/// starting at `t` (s), each step at full speed on the slower joint: a
/// trajectory whose first point is `(t, from)`.
pub(super) fn timed_move(
    plane: &FocalPlane,
    i: usize,
    from: JointAngles,
    cells: &[JointAngles],
    t: f64,
) -> RobotTrajectory {
    let g = &plane.geometry;
    let mut mv = RobotTrajectory {
        robot: plane.robots[i].id,
        alpha: JointPath {
            points: vec![(t, from.alpha)],
        },
        beta: JointPath {
            points: vec![(t, from.beta)],
        },
    };
    let mut tk = t;
    let mut last = from;
    // The point of the last step and that step, pushed only where the
    // next step goes another way: a grid path's runs of equal steps are
    // one line at one speed (bench seed 0: 297 points of robot 1's, most
    // of them on three lines), and fewer points are less memory and less
    // to look up in every later check.
    let mut pending: Option<(f64, JointAngles, (f64, f64))> = None;
    for &next in &cells[1..] {
        let dt = g.move_time_s(last, next);
        // Steps under 1e-4 s (about 1e-3 degrees, a tenth of the arrival
        // tolerance) are dropped: at a clock of minutes their speed would be
        // at the mercy of rounding.
        if dt < 1e-4 {
            continue;
        }
        let step = (next.alpha - last.alpha, next.beta - last.beta);
        if let Some((tp, p, was)) = pending
            && !same_step(was, step)
        {
            mv.alpha.points.push((tp, p.alpha));
            mv.beta.points.push((tp, p.beta));
        }
        tk += dt;
        pending = Some((tk, next, step));
        last = next;
    }
    if let Some((tp, p, _)) = pending {
        mv.alpha.points.push((tp, p.alpha));
        mv.beta.points.push((tp, p.beta));
    }
    mv
}

/// Whether two grid steps (degrees) are the same but for rounding (the
/// cells' angles are the start's plus whole degrees).
fn same_step(a: (f64, f64), b: (f64, f64)) -> bool {
    (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9
}

/// Whether robot `i` moving along `mv` (from its first point on, then
/// standing at its end) keeps [`CLEAR_MM`] from robot `k` on its path.
fn clear_of(
    plane: &FocalPlane,
    i: usize,
    mv: &RobotTrajectory,
    k: usize,
    path: &RobotTrajectory,
) -> bool {
    // The top speed of any capsule point at full joint speeds (mm/s).
    let g = &plane.geometry;
    let v = g.arm_travel_mm(g.alpha_speed_dps, g.beta_speed_dps);
    let mover = |p: &RobotTrajectory| Mover {
        end_s: p.end_s(),
        speed_mm_s: v,
    };
    keeps_margin(
        mv.alpha.points[0].0,
        mover(mv),
        mover(path),
        CLEAR_MM,
        0.0,
        |t| {
            plane
                .capsule(i, mv.at(t))
                .clearance(&plane.capsule(k, path.at(t)))
        },
    )
}

/// The earliest start (s) for robot `i`'s move through `cells`, no earlier
/// than `own` (its own last move's end) and no later than `sweep_start`
/// (the sweep rule's start, always safe). `waits[n]` pairs each neighbour
/// `plane.neighbours(i)[n]` with when its last move that meets this one's
/// sweep ends (`own` or earlier if none does): a neighbour done with those
/// by a start keeps clear by the sweep rule, any other is checked in time.
pub(super) fn earliest_start(
    plane: &FocalPlane,
    i: usize,
    cells: &[JointAngles],
    paths: &[RobotTrajectory],
    waits: &[f64],
    own: f64,
    sweep_start: f64,
) -> f64 {
    if sweep_start <= own {
        return sweep_start;
    }
    let mut candidates: Vec<f64> = waits
        .iter()
        .copied()
        .filter(|&w| w > own && w < sweep_start)
        .collect();
    let steps = ((sweep_start - own) / CANDIDATE_STEP_S).ceil() as usize;
    candidates.extend((0..steps).map(|k| own + k as f64 * CANDIDATE_STEP_S));
    candidates.sort_by(f64::total_cmp);
    candidates.dedup();
    // At most `CANDIDATES`, spread over the whole range.
    let keep = candidates.len().div_ceil(CANDIDATES).max(1);
    let from = paths[i].at(f64::INFINITY);
    for (n, &t) in candidates.iter().enumerate() {
        if n % keep != 0 && t != own {
            continue;
        }
        let mv = timed_move(plane, i, from, cells, t);
        let ok = plane
            .neighbours(i)
            .iter()
            .zip(waits)
            .all(|(&k, &w)| w <= t || clear_of(plane, i, &mv, k, &paths[k]));
        if ok {
            return t;
        }
    }
    sweep_start
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use crate::focal_plane::Configuration;
    use crate::layout::Layout;
    use crate::robot::RobotGeometry;
    use crate::trajectory::Trajectory;
    use crate::verify::{VerifyOptions, verify};

    #[test]
    fn a_timed_move_keeps_only_its_corners() {
        let plane = FocalPlane::bench19();
        let a = |alpha, beta| JointAngles::new(alpha, beta);
        let from = a(100.25, 120.5);
        // Ten alpha steps, five diagonal ones, a tiny one (dropped), three
        // beta steps: grid cells off the whole degrees, as a search's are.
        let mut cells: Vec<JointAngles> =
            (0..=10).map(|k| a(100.25 + f64::from(k), 120.5)).collect();
        cells.extend((1..=5).map(|k| a(110.25 + f64::from(k), 120.5 + f64::from(k))));
        cells.push(a(115.25, 125.500_001));
        cells.extend((1..=3).map(|k| a(115.25, 125.5 + f64::from(k))));
        let mv = timed_move(&plane, 0, from, &cells, 2.0);
        let times: Vec<f64> = mv.alpha.points.iter().map(|p| p.0).collect();
        let step = 1.0 / 12.0;
        let expected = [2.0, 2.0 + 10.0 * step, 2.0 + 15.0 * step, 2.0 + 18.0 * step];
        assert_eq!(times.len(), expected.len(), "{times:?}");
        for (t, e) in times.iter().zip(expected) {
            assert!((t - e).abs() < 1e-9, "{times:?}");
        }
        assert_eq!(mv.alpha.points[1].1, 110.25);
        assert_eq!(*mv.beta.points.last().unwrap(), (times[3], 128.5));
        // Between its corners it moves as the cell-by-cell path does.
        assert!((mv.alpha.at(2.0 + 3.5 * step) - 103.75).abs() < 1e-9);
    }

    /// Poses every degree from `a` to `b` (both joints linear).
    fn line(a: JointAngles, b: JointAngles) -> Vec<JointAngles> {
        let n = (b.alpha - a.alpha)
            .abs()
            .max((b.beta - a.beta).abs())
            .ceil() as usize;
        (0..=n)
            .map(|s| {
                let f = s as f64 / n as f64;
                JointAngles::new(
                    a.alpha + f * (b.alpha - a.alpha),
                    a.beta + f * (b.beta - a.beta),
                )
            })
            .collect()
    }

    fn clearance(plane: &FocalPlane, i: usize, a: JointAngles, k: usize, b: JointAngles) -> f64 {
        plane.capsule(i, a).clearance(&plane.capsule(k, b))
    }

    /// A robot `k` retracting (beta to 180) out of the way of robot `i`,
    /// whose first arm turns into where `k`'s arm was: `(i's cells, k's
    /// start, k's end)`, found on a coarse grid of poses.
    fn hand_over(
        plane: &FocalPlane,
        i: usize,
        k: usize,
    ) -> (Vec<JointAngles>, JointAngles, JointAngles) {
        let grid = |step: usize, max: usize| (0..=max / step).map(move |s| (s * step) as f64);
        for ak in grid(15, 345) {
            for bk in grid(15, 150) {
                let (sk, ek) = (JointAngles::new(ak, bk), JointAngles::new(ak, 180.0));
                let k_move = line(sk, ek);
                for bi in [0.0, 30.0, 60.0] {
                    for ai in grid(15, 345) {
                        for turn in [-90.0, -60.0, 60.0, 90.0] {
                            let (si, ti) =
                                (JointAngles::new(ai, bi), JointAngles::new(ai + turn, bi));
                            if !(0.0..=360.0).contains(&ti.alpha) {
                                continue;
                            }
                            let i_move = line(si, ti);
                            let fits = clearance(plane, i, ti, k, sk) < 0.0
                                && k_move.iter().all(|&p| clearance(plane, i, si, k, p) > 1.0)
                                && i_move.iter().all(|&p| clearance(plane, i, p, k, ek) > 1.0);
                            if fits {
                                return (i_move, sk, ek);
                            }
                        }
                    }
                }
            }
        }
        panic!("no hand-over pose on the grid");
    }

    #[test]
    fn a_move_into_room_being_left_starts_before_the_room_is_empty() {
        // Two robots a pitch apart, alone.
        let plane = FocalPlane::new(&Layout::hex(2, 22.4), RobotGeometry::paper_bench());
        let (i, k) = (0, 1);
        assert_eq!(plane.neighbours(i), &[k]);
        let (cells, sk, ek) = hand_over(&plane, i, k);
        let folded = Configuration::folded(plane.len());
        let mut start = folded.clone();
        start.angles[i] = cells[0];
        start.angles[k] = sk;
        let mut paths: Vec<RobotTrajectory> = (0..plane.len())
            .map(|r| timed_move(&plane, r, start.angles[r], &[start.angles[r]], 0.0))
            .collect();
        paths[k] = timed_move(&plane, k, sk, &line(sk, ek), 0.0);
        let k_end = paths[k].end_s();
        let mut waits = vec![f64::NEG_INFINITY; plane.neighbours(i).len()];
        waits[0] = k_end;

        // Robot k leaving: the move may start before k is done.
        let t = earliest_start(&plane, i, &cells, &paths, &waits, 0.0, k_end);
        assert!(t < k_end, "start {t} s, k done at {k_end} s");
        let mut both = paths.clone();
        let mut mv = timed_move(&plane, i, cells[0], &cells, t);
        if t > 0.0 {
            mv.alpha.points.insert(0, (0.0, cells[0].alpha));
            mv.beta.points.insert(0, (0.0, cells[0].beta));
        }
        both[i] = mv;
        let report = verify(
            &plane,
            &start,
            &Trajectory { robots: both },
            &VerifyOptions::default(),
        );
        assert!(report.ok, "{:?}", report.violations);
        assert!(report.min_clearance_mm >= CLEAR_MM / 2.0);

        // Robot k staying where it is: no earlier start keeps clear of it,
        // so the sweep rule's start stands.
        paths[k] = timed_move(&plane, k, sk, &[sk], 0.0);
        let t = earliest_start(&plane, i, &cells, &paths, &waits, 0.0, k_end);
        assert_eq!(t, k_end);
    }
}
