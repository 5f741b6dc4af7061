//! The retraction of two robots that bar each other: a search over both
//! robots' joint spaces at once, one robot moving at a time.
//!
//! Where each of two unfolded arms is the only thing in the other's way
//! (robots 3945 and 4166 of `hex:5000`, seed 0, from their targets), no
//! single-robot search gets either out, and no pose of one found by
//! [`super::dead_end::make_way`] frees the other. Searching the pair's
//! joint space (4-D) finds the dance: one steps back, the other slips by.
//! Moves alternate between the two robots, each with the other standing
//! still, so every segment is an ordinary fallback move (a wave of one
//! robot) and the sweep rule schedules them as any other.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;

use super::Wave;
use super::search::{GRID_DEG, STEPS, step_clear, steps};

/// The most joint states a pair search expands before it gives up.
const MAX_EXPANDED: usize = 200_000;

/// How much the estimate of the time to go is inflated.
const WEIGHT: f64 = 3.0;

/// Waves (one robot each) bringing robots `a` and `b` to beta 180 degrees
/// from `angles`, everything else standing still, keeping `margin_mm`
/// (mm) between cells and checking steps near contact at their quarter
/// points, as [`super::search`] does. `None` if the search finds no way
/// within [`MAX_EXPANDED`] states.
pub(super) fn retract_pair(
    plane: &FocalPlane,
    angles: &[JointAngles],
    a: usize,
    b: usize,
    margin_mm: f64,
) -> Option<Vec<Wave>> {
    let g = &plane.geometry;
    let pair = [a, b];
    let from = [angles[a], angles[b]];
    let ranges = from.map(|f| {
        (
            steps(f.alpha, g.alpha_range.min_deg, g.alpha_range.max_deg),
            steps(f.beta, g.beta_range.min_deg, g.beta_range.max_deg),
        )
    });
    let at = |r: usize, (ka, kb): (i64, i64)| {
        JointAngles::new(
            from[r].alpha + ka as f64 * GRID_DEG,
            from[r].beta + kb as f64 * GRID_DEG,
        )
    };
    // Clearance of robot r at `p` from everything but the other robot.
    let still = |r: usize, p: JointAngles| {
        let c = plane.capsule(pair[r], p);
        let robots = plane
            .neighbours(pair[r])
            .iter()
            .filter(|&&k| k != pair[1 - r])
            .map(|&k| c.clearance(&plane.capsule(k, angles[k])));
        let posts = plane
            .fiducials_near(pair[r])
            .iter()
            .map(|&f| c.clearance_to_circle(&plane.fiducials[f].circle));
        robots.chain(posts).fold(f64::INFINITY, f64::min)
    };
    let mut still_memo: FxHashMap<(usize, i64, i64), f64> = FxHashMap::default();
    let mut still_at = |r: usize, k: (i64, i64)| {
        *still_memo
            .entry((r, k.0, k.1))
            .or_insert_with(|| still(r, at(r, k)))
    };
    let between =
        |p: JointAngles, q: JointAngles| plane.capsule(a, p).clearance(&plane.capsule(b, q));
    // Robot r's clearance from the other (at `other`), and from everything.
    let mutual = |r: usize, p: JointAngles, other: JointAngles| {
        if r == 0 {
            between(p, other)
        } else {
            between(other, p)
        }
    };
    let clearance =
        |r: usize, p: JointAngles, other: JointAngles| still(r, p).min(mutual(r, p, other));
    // Whether robot r may step from `p` to `q` (clearances `cp`, `cq`),
    // the other standing at `other`.
    let edge_free = |r: usize, p: JointAngles, q: JointAngles, cp: f64, cq: f64, other| {
        step_clear(g, p, q, (cp, cq), margin_mm, |m| clearance(r, m, other))
    };
    let step_s = (GRID_DEG / g.alpha_speed_dps).max(GRID_DEG / g.beta_speed_dps);
    // Weighted A*: the search wants a way, not the shortest; the plain
    // estimate (beta still to go) let it fill 200,000 states of the
    // fixture in the tests without reaching the goal, three times it
    // finds a way in a fraction of a second.
    let to_go = |s: &State| {
        WEIGHT
            * (0..2)
                .map(|r| (at(r, s[r]).beta - 180.0).abs() / g.beta_speed_dps)
                .sum::<f64>()
    };
    type State = [(i64, i64); 2];
    let start: State = [(0, 0), (0, 0)];
    let mut cost: FxHashMap<State, f64> = FxHashMap::default();
    cost.insert(start, 0.0);
    let mut parent: FxHashMap<State, State> = FxHashMap::default();
    let mut open = BinaryHeap::new();
    let nanos = |t: f64| (t * 1e9).round() as i64;
    open.push((Reverse(nanos(to_go(&start))), start));
    let mut expanded = 0;
    while let Some((Reverse(f), s)) = open.pop() {
        let here = [at(0, s[0]), at(1, s[1])];
        let c = cost[&s];
        if f > nanos(c + to_go(&s)) {
            continue;
        }
        expanded += 1;
        if expanded > MAX_EXPANDED {
            return None;
        }
        if let Some(ends) = finish(here, &clearance, &edge_free, margin_mm) {
            let mut states = vec![s];
            while let Some(p) = parent.get(states.last().expect("a start")) {
                states.push(*p);
            }
            states.reverse();
            return Some(waves(pair, &states, &at, ends));
        }
        for r in 0..2 {
            let (a_rng, b_rng) = ranges[r];
            let cr = still_at(r, s[r]).min(mutual(r, here[r], here[1 - r]));
            for (da, db) in STEPS {
                let k = (s[r].0 + da, s[r].1 + db);
                if k.0 < a_rng.0 || k.0 > a_rng.1 || k.1 < b_rng.0 || k.1 > b_rng.1 {
                    continue;
                }
                let mut next = s;
                next[r] = k;
                let nc = c + step_s;
                if cost.get(&next).is_some_and(|&old| old <= nc) {
                    continue;
                }
                let still_k = still_at(r, k);
                if still_k < margin_mm {
                    continue;
                }
                let there = at(r, k);
                let ck = still_k.min(mutual(r, there, here[1 - r]));
                if ck < margin_mm || !edge_free(r, here[r], there, cr, ck, here[1 - r]) {
                    continue;
                }
                cost.insert(next, nc);
                parent.insert(next, s);
                open.push((Reverse(nanos(nc + to_go(&next))), next));
            }
        }
    }
    None
}

/// The last steps to beta 180 degrees from `here`, robot 0 then robot 1,
/// when both are within a grid step of it and the steps keep clear.
fn finish(
    here: [JointAngles; 2],
    clearance: &impl Fn(usize, JointAngles, JointAngles) -> f64,
    edge_free: &impl Fn(usize, JointAngles, JointAngles, f64, f64, JointAngles) -> bool,
    margin_mm: f64,
) -> Option<[JointAngles; 2]> {
    let mut now = here;
    for r in 0..2 {
        if (now[r].beta - 180.0).abs() > GRID_DEG + 1e-9 {
            return None;
        }
        let end = JointAngles::new(now[r].alpha, 180.0);
        let (cp, ce) = (
            clearance(r, now[r], now[1 - r]),
            clearance(r, end, now[1 - r]),
        );
        if ce < margin_mm || !edge_free(r, now[r], end, cp, ce, now[1 - r]) {
            return None;
        }
        now[r] = end;
    }
    Some(now)
}

/// The searched states as waves: each run of steps by one robot is a move.
fn waves(
    pair: [usize; 2],
    states: &[[(i64, i64); 2]],
    at: &impl Fn(usize, (i64, i64)) -> JointAngles,
    ends: [JointAngles; 2],
) -> Vec<Wave> {
    let last = *states.last().expect("a start");
    // Every step (robot, from, to), the last steps to the ends included.
    let steps = states
        .windows(2)
        .map(|w| {
            let r = usize::from(w[0][0] == w[1][0]);
            (r, at(r, w[0][r]), at(r, w[1][r]))
        })
        .chain(
            (0..2)
                .map(|r| (r, at(r, last[r]), ends[r]))
                .filter(|(_, p, q)| p != q),
        );
    let mut out: Vec<(usize, Vec<JointAngles>)> = Vec::new();
    for (r, p, q) in steps {
        match out.last_mut() {
            Some((i, cells)) if *i == r => cells.push(q),
            _ => out.push((r, vec![p, q])),
        }
    }
    out.into_iter()
        .map(|(r, cells)| vec![(pair[r], cells)])
        .collect()
}
