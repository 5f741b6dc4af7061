//! One coordination by cooperative artificial potential fields (the paper's
//! eqs. 2 and 3), integrated in small sub-steps with a safety hold.
//!
//! Field and control law, per robot i with joint angles theta_i, target
//! angles theta_iT and neighbourhood N_i (see `docs/algorithm.md`):
//!
//! - attraction, in joint space: `-(l1 + l3 |N_i|) k (theta_i - theta_iT)`
//!   (deg/s). The cooperative term's gradient in robot i's own joints is the
//!   global sum's: its own attraction weighted by `l1 + l3 |N_i|`.
//! - repulsion between second-arm capsules: with `r` the distance between the
//!   two collision segments, `v = l2 min(0, f)^2`,
//!   `f = (r^2 - D^2) / (r^2 - d^2)` (the squared form: zero beyond D, C1 at D,
//!   unbounded as r approaches d); its gradient at the closest point of robot
//!   i's segment, mapped to joint rates by that point's Jacobian transposed.
//! - each joint saturated at its speed and kept inside its range.
//!
//! Safety hold: a robot's sub-step is taken only if its capsule then keeps
//! at least `hold_margin_mm` from every robot it can touch (as they stand
//! after the robots before it moved) and from every fiducial; otherwise it
//! holds still for that sub-step. A sub-step moves no arm point more than
//! the margin, so the motion between sub-steps cannot close the gap either;
//! the independent verifier confirms every plan.

use glam::DVec2;

use super::completeness::Weights;
use super::{CapfParams, RobotOutcome};
use crate::collision::{Capsule, closest_points, segments_apart};
use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

/// What one coordination produced.
pub(crate) struct Run {
    /// Each robot's path, sampled at every sub-step (plane order).
    pub paths: Vec<RobotTrajectory>,
    /// Each robot's arrival.
    pub outcomes: Vec<RobotOutcome>,
    /// When the last robot arrived or the run stopped (s).
    pub end_s: f64,
}

/// A robot passes a waypoint of its route within this (deg).
const WAYPOINT_TOLERANCE_DEG: f64 = 1.0;

/// Over how many degrees from its target a robot's repulsion fades out.
const REPULSION_FADE_DEG: f64 = 10.0;

/// A robot that has not come this much closer to its target (deg)...
const STALL_PROGRESS_DEG: f64 = 1.0;
/// ...for this long (s) is stalled.
const STALL_S: f64 = 2.0;

/// A yielding robot retreats to where its path was this long ago (s)...
const RETREAT_S: f64 = 4.0;
/// ...for at most this long (s), and once there waits `YIELD_HOLD_S` more
/// before it heads for its target again.
const YIELD_S: f64 = 8.0;
const YIELD_HOLD_S: f64 = 1.0;

fn perp(v: DVec2) -> DVec2 {
    DVec2::new(-v.y, v.x)
}

/// Simulates the coordination of every working robot from `start` along its
/// route of waypoints to its target, the route's last point (plane order;
/// disabled robots hold their start angles).
pub(crate) fn run(
    plane: &FocalPlane,
    start: &[JointAngles],
    routes: &[Vec<JointAngles>],
    weights: &[Weights],
    p: &CapfParams,
) -> Run {
    let targets: Vec<JointAngles> = routes
        .iter()
        .map(|r| *r.last().expect("a route has its target"))
        .collect();
    let mut leg = vec![0usize; routes.len()];
    let g = &plane.geometry;
    let n = plane.len();
    let dt = p.time_step_s / p.sub_steps as f64;
    let mut angles = start.to_vec();
    // Each joint's path, simplified as it is recorded: a point every
    // sub-step for 40 s took 51 kB per robot before the end, most of the
    // peak memory of a large plane (`docs/algorithm.md`).
    let mut traces: Vec<[Trace; 2]> = start
        .iter()
        .map(|a| [Trace::new(a.alpha), Trace::new(a.beta)])
        .collect();
    let mut outcomes: Vec<RobotOutcome> = (0..n)
        .map(|i| RobotOutcome {
            robot: plane.robots[i].id,
            arrived: !plane.robots[i].enabled || angles[i] == targets[i],
            arrival_s: 0.0,
            oscillations: 0,
            path_deg: 0.0,
            by_field: false,
            reason: None,
        })
        .collect();
    let mut last_rate = vec![(0.0f64, 0.0f64); n];
    let mut capsules: Vec<Capsule> = (0..n).map(|i| plane.capsule(i, angles[i])).collect();
    let d_env = p.envelope_mm;
    let len = g.collision_len_mm();
    // Segments this far apart keep the hold margin between their capsules.
    let hold_mm = p.hold_margin_mm + 2.0 * g.collision_buffer_mm;
    let steps = (p.max_time_s / dt).ceil() as usize;
    let mut t = 0.0;
    let mut best_error = vec![f64::INFINITY; n];
    let mut last_progress = vec![0.0f64; n];
    let mut yield_until = vec![f64::NEG_INFINITY; n];
    let mut yield_goal = start.to_vec();
    let mut any_progress = 0.0f64;
    for _ in 0..steps {
        if outcomes.iter().all(|o| o.arrived) || t - any_progress > p.deadlock_s {
            break;
        }
        t += dt;
        // Rates from the field, all robots seeing the same configuration.
        let rates: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                if !plane.robots[i].enabled {
                    return (0.0, 0.0);
                }
                // A yielding robot heads for its retracted pose (beta folded)
                // instead of its target, making room for the robot it blocks.
                let back = yield_goal[i];
                if yield_until[i] > t
                    && (angles[i].alpha - back.alpha)
                        .abs()
                        .max((angles[i].beta - back.beta).abs())
                        < 0.5
                {
                    // Back where it was: stay a last moment, then resume.
                    yield_until[i] = yield_until[i].min(t + YIELD_HOLD_S);
                }
                let goal = if yield_until[i] > t {
                    back
                } else {
                    routes[i][leg[i]]
                };
                let weight = weights[i].l1 + weights[i].l3 * plane.adjacent(i).len() as f64;
                let (_, (ga, gb)) = field(plane, i, angles[i], goal, weight, &capsules, p);
                let (ra, rb) = (-p.gain * ga, -p.gain * gb);
                (
                    ra.clamp(-g.alpha_speed_dps, g.alpha_speed_dps),
                    rb.clamp(-g.beta_speed_dps, g.beta_speed_dps),
                )
            })
            .collect();
        for i in 0..n {
            if !plane.robots[i].enabled {
                continue;
            }
            let (ra, rb) = rates[i];
            if ra == 0.0 && rb == 0.0 {
                continue;
            }
            // Within the margin of another arm (or a fiducial) a robot may
            // only move away; when the full step is barred, it slides: one
            // joint alone, if that is allowed.
            let allowed = |next: JointAngles, capsule: &Capsule| {
                plane.neighbours(i).iter().all(|&k| {
                    if segments_apart(capsule.segment, capsules[k].segment, len, hold_mm) {
                        return true;
                    }
                    let after = capsule.clearance(&capsules[k]);
                    after >= p.hold_margin_mm || after >= capsules[i].clearance(&capsules[k])
                }) && plane.fiducials_near(i).iter().all(|&f| {
                    capsule.clearance_to_circle(&plane.fiducials[f].circle) >= p.hold_margin_mm
                }) && next != angles[i]
            };
            let mut chosen = None;
            for (ca, cb) in [(ra, rb), (ra, 0.0), (0.0, rb)] {
                if ca == 0.0 && cb == 0.0 {
                    continue;
                }
                let next = JointAngles::new(
                    (angles[i].alpha + ca * dt).clamp(g.alpha_range.min_deg, g.alpha_range.max_deg),
                    (angles[i].beta + cb * dt).clamp(g.beta_range.min_deg, g.beta_range.max_deg),
                );
                let capsule = plane.capsule(i, next);
                if allowed(next, &capsule) {
                    chosen = Some((ca, cb, next, capsule));
                    break;
                }
            }
            let safe = chosen.is_some();
            let (ra, rb, next, capsule) = chosen.unwrap_or((0.0, 0.0, angles[i], capsules[i]));
            let o = &mut outcomes[i];
            o.path_deg += (next.alpha - angles[i].alpha).abs() + (next.beta - angles[i].beta).abs();
            let flips = |old: f64, new: f64| old * new < 0.0 && old.abs().min(new.abs()) > 1e-3;
            o.oscillations +=
                usize::from(flips(last_rate[i].0, ra)) + usize::from(flips(last_rate[i].1, rb));
            if ra != 0.0 {
                last_rate[i].0 = ra;
            }
            if rb != 0.0 {
                last_rate[i].1 = rb;
            }
            angles[i] = next;
            if safe {
                capsules[i] = capsule;
            }
            traces[i][0].push(t, next.alpha);
            traces[i][1].push(t, next.beta);
            let waypoint = routes[i][leg[i]];
            if leg[i] + 1 < routes[i].len()
                && (next.alpha - waypoint.alpha)
                    .abs()
                    .max((next.beta - waypoint.beta).abs())
                    < WAYPOINT_TOLERANCE_DEG
            {
                leg[i] += 1;
            }
            let close = (next.alpha - targets[i].alpha).abs() < p.arrival_tolerance_deg
                && (next.beta - targets[i].beta).abs() < p.arrival_tolerance_deg;
            if close && !o.arrived {
                o.arrival_s = t;
            }
            o.arrived = close;
        }
        // Deadlock fallback: a robot that has not come closer to its target
        // for STALL_S makes the lower-priority robots crowding it (higher
        // index) retreat along their paths, or retreats itself when all of
        // them have priority over it.
        let crowd_mm = d_env - 2.0 * g.collision_buffer_mm;
        for i in 0..n {
            if !plane.robots[i].enabled || outcomes[i].arrived || yield_until[i] > t {
                continue;
            }
            let error = (angles[i].alpha - targets[i].alpha)
                .abs()
                .max((angles[i].beta - targets[i].beta).abs());
            if error < best_error[i] - STALL_PROGRESS_DEG {
                best_error[i] = error;
                last_progress[i] = t;
                any_progress = t;
                continue;
            }
            if t - last_progress[i] < STALL_S {
                continue;
            }
            let crowding: Vec<usize> = plane
                .neighbours(i)
                .iter()
                .copied()
                .filter(|&k| {
                    plane.robots[k].enabled && capsules[i].clearance(&capsules[k]) < crowd_mm
                })
                .collect();
            let lower: Vec<usize> = crowding.iter().copied().filter(|&k| k > i).collect();
            let yielders = if lower.is_empty() { vec![i] } else { lower };
            for k in yielders {
                // Retreat along its own path to where it was RETREAT_S ago;
                // a robot that has not moved since then (one at its target)
                // retracts its second arm instead.
                let back = JointAngles::new(
                    traces[k][0].recent_at(t - RETREAT_S),
                    traces[k][1].recent_at(t - RETREAT_S),
                );
                let moved = (back.alpha - angles[k].alpha)
                    .abs()
                    .max((back.beta - angles[k].beta).abs());
                let back = if moved < 5.0 {
                    JointAngles::new(angles[k].alpha, JointAngles::FOLDED.beta)
                } else {
                    back
                };
                yield_goal[k] = back;
                yield_until[k] = t + YIELD_S;
                last_progress[k] = t + YIELD_S;
                best_error[k] = f64::INFINITY;
            }
            last_progress[i] = t;
            best_error[i] = error;
        }
    }
    for o in &mut outcomes {
        o.by_field = o.arrived;
    }
    let paths: Vec<RobotTrajectory> = plane
        .robots
        .iter()
        .zip(traces)
        .map(|(r, [alpha, beta])| RobotTrajectory {
            robot: r.id,
            alpha: alpha.finish(),
            beta: beta.finish(),
        })
        .collect();
    let end_s = outcomes
        .iter()
        .map(|o| o.arrival_s)
        .fold(0.0, f64::max)
        .max(if outcomes.iter().all(|o| o.arrived) {
            0.0
        } else {
            t
        });
    Run {
        paths,
        outcomes,
        end_s,
    }
}

/// Robot `i`'s field at angles `a` (deg) with its neighbours' capsules as in
/// `capsules`, which holds robot i's own capsule at `a` too (the run keeps
/// every robot's capsule at hand; working it out again was two sines and
/// two cosines a robot and sub-step): the potential
/// `weight/2 |a - goal|^2 + sum_k fade l2 min(0, f_k)^2` (deg^2) and its
/// gradient in joint space (per degree). The repulsion fades out over the
/// last `REPULSION_FADE_DEG` to the goal, so the target stays an
/// equilibrium even when a neighbour's target is within the envelope (the
/// completeness condition's `Gamma(t) t = 0`); the fade factor is held
/// fixed in the gradient (the safety hold keeps the arms apart).
pub(crate) fn field(
    plane: &FocalPlane,
    i: usize,
    a: JointAngles,
    goal: JointAngles,
    weight: f64,
    capsules: &[Capsule],
    p: &CapfParams,
) -> (f64, (f64, f64)) {
    let (da, db) = (a.alpha - goal.alpha, a.beta - goal.beta);
    let mut potential = 0.5 * weight * (da * da + db * db);
    let (mut ga, mut gb) = (weight * da, weight * db);
    let base = plane.robots[i].base;
    let own = capsules[i].segment;
    // The elbow, for the second joint's Jacobian: only where a neighbour
    // is within the envelope.
    let mut elbow = None;
    let fade = (da.abs().max(db.abs()) / REPULSION_FADE_DEG).min(1.0);
    let (d_env2, d_safe2) = (p.envelope_mm.powi(2), p.safety_mm.powi(2));
    let len = plane.geometry.collision_len_mm();
    for &k in plane.neighbours(i) {
        if segments_apart(own, capsules[k].segment, len, p.envelope_mm) {
            continue;
        }
        let (pi, pk) = closest_points(own, capsules[k].segment);
        let r2 = pi.distance_squared(pk);
        if r2 >= d_env2 {
            continue;
        }
        // Inside the safety radius the barrier is infinite: push with the
        // largest finite value just outside it.
        let r2 = r2.max(d_safe2 * 1.0001);
        let f = (r2 - d_env2) / (r2 - d_safe2);
        let df = (d_env2 - d_safe2) / (r2 - d_safe2).powi(2);
        potential += fade * p.l2 * f * f;
        // d(l2 f^2)/dp = l2 2 f f' 2 (p - p_k), at the closest point p.
        let grad = fade * p.l2 * 2.0 * f * df * 2.0 * (pi - pk);
        // The closest point's Jacobian (mm per degree).
        let ja = perp(pi - base) * 1f64.to_radians();
        let elbow = *elbow.get_or_insert_with(|| plane.geometry.elbow(base, a));
        let jb = perp(pi - elbow) * 1f64.to_radians();
        ga += ja.dot(grad);
        gb += jb.dot(grad);
    }
    (potential, (ga, gb))
}

/// One joint's path as the field records it, a point per sub-step: kept
/// are the points where its speed changes (within 1e-9 deg/s: the motion
/// between them is the same line), decided as the next point comes, and
/// the points of the last [`RETREAT_S`] as they came, which the yielding
/// rule looks back on. The same points as recording them all and
/// simplifying at the end.
struct Trace {
    kept: Vec<(f64, f64)>,
    /// The last of `kept`, here beside the pending point: read every
    /// sub-step, and the tail of one of thousands of vectors was a cache
    /// miss each time (`perf`, `csa plan --layout hex:5000`).
    last_kept: (f64, f64),
    /// The last point, kept or dropped when the next one shows whether the
    /// speed changes there.
    pending: Option<(f64, f64)>,
    /// How many points came.
    count: usize,
    /// The points of the last [`RETREAT_S`] and the one before them, and
    /// up to 64 earlier ones (from time 0 until then).
    recent: Vec<(f64, f64)>,
}

impl Trace {
    /// A path starting at `deg` at time 0.
    fn new(deg: f64) -> Self {
        Self {
            kept: vec![(0.0, deg)],
            last_kept: (0.0, deg),
            pending: None,
            count: 1,
            recent: vec![(0.0, deg)],
        }
    }

    /// The angle `deg` at time `t` (s), later than every point before.
    fn push(&mut self, t: f64, deg: f64) {
        if let Some(a) = self.pending {
            let prev = self.last_kept;
            let v1 = (a.1 - prev.1) / (a.0 - prev.0);
            let v2 = (deg - a.1) / (t - a.0);
            if (v1 - v2).abs() > 1e-9 {
                self.kept.push(a);
                self.last_kept = a;
            }
        }
        self.pending = Some((t, deg));
        self.count += 1;
        self.recent.push((t, deg));
        // Looks back never go earlier than RETREAT_S before the latest
        // point: the points before the last one at or before then go (in
        // batches, so that each point is moved about once). The times are
        // ascending, so more than 64 of them are that old exactly when the
        // 65th is: one comparison a push, where a binary search each time
        // (its loads missing the cache) was an eighth of the planning at
        // 2000 robots (`perf record csa plan --layout hex:2000`).
        let limit = t - RETREAT_S;
        if self.recent.get(64).is_some_and(|p| p.0 <= limit) {
            let old = self.recent.partition_point(|p| p.0 <= limit);
            self.recent.drain(..old - 1);
        }
    }

    /// The angle at time `t` (s), no more than [`RETREAT_S`] before the
    /// latest point: as [`JointPath::at`] on the whole path.
    fn recent_at(&self, t: f64) -> f64 {
        crate::trajectory::angle_at(&self.recent, t)
    }

    /// The path: the kept points and the last one, and a single point for
    /// a joint that never moved after its start.
    fn finish(self) -> JointPath {
        let mut points = self.kept;
        points.extend(self.pending);
        if self.count > 2 && points.len() == 2 && points[0].1 == points[1].1 {
            points.truncate(1);
        }
        JointPath { points }
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn a_trace_keeps_where_the_speed_changes_and_looks_back_as_the_whole_path() {
        let dt = 0.025;
        // At rest, then 0.3 degrees a sub-step, then slowing each sub-step.
        let deg = |k: usize| match k {
            0..40 => 10.0,
            40..400 => 10.0 + 0.3 * (k - 40) as f64,
            _ => 118.0 + 0.3 * (k - 400) as f64 - 0.001 * ((k - 400) * (k - 400)) as f64,
        };
        let mut trace = Trace::new(deg(0));
        let mut whole = JointPath::hold(deg(0));
        for k in 1..600 {
            let t = k as f64 * dt;
            trace.push(t, deg(k));
            whole.points.push((t, deg(k)));
            for back in [0.0, 0.01, 1.0, 2.5, RETREAT_S] {
                assert_eq!(
                    trace.recent_at(t - back),
                    whole.at(t - back),
                    "{t} s - {back}"
                );
            }
        }
        let kept = trace.finish();
        // The rest and the steady run are lines; the slowing keeps every point.
        let steady = kept
            .points
            .iter()
            .filter(|p| p.0 > 1.0 && p.0 < 9.9)
            .count();
        assert_eq!(steady, 0, "{:?}", &kept.points[..6]);
        assert!(kept.points.len() > 190 && kept.points.len() < 205);
        for k in 0..600 {
            let t = k as f64 * dt;
            assert!((kept.at(t) - whole.at(t)).abs() < 1e-9, "{t} s");
        }
        // A joint that never moves keeps its start alone.
        let mut still = Trace::new(5.0);
        for k in 1..10 {
            still.push(k as f64 * dt, 5.0);
        }
        assert_eq!(still.finish().points, vec![(0.0, 5.0)]);
    }

    /// The field's gradient against central differences, away from the
    /// target (no fade) and with neighbours inside the envelope.
    #[test]
    fn gradient_matches_finite_differences() {
        let plane = FocalPlane::bench19();
        let p = CapfParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut compared = 0;
        while compared < 200 {
            let angles: Vec<JointAngles> = (0..plane.len())
                .map(|_| {
                    JointAngles::new(rng.random_range(20.0..340.0), rng.random_range(20.0..340.0))
                })
                .collect();
            let capsules: Vec<Capsule> = (0..plane.len())
                .map(|k| plane.capsule(k, angles[k]))
                .collect();
            let i = 0;
            let clear = plane
                .neighbours(i)
                .iter()
                .map(|&k| capsules[i].clearance(&capsules[k]));
            let closest = clear.fold(f64::INFINITY, f64::min);
            // Inside the envelope (clearance < D - 2 buffers), outside d.
            if !(0.2..2.8).contains(&closest) {
                continue;
            }
            let goal = JointAngles::new(angles[i].alpha + 40.0, angles[i].beta - 35.0);
            let (_, (ga, gb)) = field(&plane, i, angles[i], goal, 1.6, &capsules, &p);
            let h = 1e-5;
            let v = |a: f64, b: f64| {
                let mut capsules = capsules.clone();
                capsules[i] = plane.capsule(i, JointAngles::new(a, b));
                field(&plane, i, JointAngles::new(a, b), goal, 1.6, &capsules, &p).0
            };
            let (a, b) = (angles[i].alpha, angles[i].beta);
            let fa = (v(a + h, b) - v(a - h, b)) / (2.0 * h);
            let fb = (v(a, b + h) - v(a, b - h)) / (2.0 * h);
            let scale = 1.0 + ga.abs().max(gb.abs());
            assert!((fa - ga).abs() < 1e-4 * scale, "alpha {fa} vs {ga}");
            assert!((fb - gb).abs() < 1e-4 * scale, "beta {fb} vs {gb}");
            compared += 1;
        }
    }
}
