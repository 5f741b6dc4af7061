//! Conflict repair after the matching: the final configuration must be
//! collision free, and adjacent assigned fibres at least the envelope apart.

use serde::{Deserialize, Serialize};

use super::heuristics::Choice;
use super::{Park, Problem, RobotAssignment};
use crate::collision::{REST_CLEARANCE_MM, segment_distance};
use crate::kinematics::Pose;
use crate::robot::JointAngles;

/// What made a target be given up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Conflict {
    /// The robot's arm at the target would overlap another robot's arm.
    Collision {
        /// The other robot's positioner id.
        with: u32,
    },
    /// The fibre would be closer than the envelope to an adjacent robot's.
    Envelope {
        /// The other robot's positioner id.
        with: u32,
        /// The fibres' distance (mm).
        distance_mm: f64,
    },
    /// The matching gave it to this robot; repair moved targets around a
    /// conflict nearby and left no conflict-free robot for it.
    Displaced,
}

/// A target the repair gave up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GivenUp {
    /// The target's index in the targets given.
    pub target: usize,
    /// The target's id.
    pub target_id: u64,
    /// The positioner id of the robot that had it.
    pub robot: u32,
    /// Why.
    pub conflict: Conflict,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    /// Candidate `cand`, elbow branch `reach` of it.
    Target { cand: usize, reach: usize },
    /// Folded (only for working robots, when parking folds).
    Folded,
    /// At its start angles (disabled robots, or parking by staying).
    Start,
}

struct State<'p, 'a> {
    p: &'p Problem<'a>,
    slots: Vec<Slot>,
    /// Each robot's pose in its slot, kept in step by [`State::put`]: the
    /// conflict checks then need no trigonometry.
    poses: Vec<Pose>,
    /// (robot, target) pairs that took part in a conflict.
    struck: Vec<(usize, usize)>,
}

/// How deep an ejection chain of the final fill goes (robots moved in turn).
const CHAIN_DEPTH: usize = 3;
/// How many robots in the way one move of an ejection chain may push.
const CHAIN_WIDTH: usize = 2;

/// What one repair produced.
#[derive(Clone, Debug)]
pub(crate) struct Outcome {
    pub robots: Vec<RobotAssignment>,
    pub given_up: Vec<GivenUp>,
    /// Targets given up that the fill did not win back.
    pub lost: usize,
    /// The (robot, target) pairs of the matching this repair started from.
    pub matched: Vec<(usize, usize)>,
    /// (robot, target) pairs that took part in a conflict.
    pub struck: Vec<(usize, usize)>,
}

impl State<'_, '_> {
    fn angles(&self, i: usize) -> JointAngles {
        match self.slots[i] {
            Slot::Target { cand, reach } => self.p.candidates[i][cand].reaches[reach].angles,
            Slot::Folded => JointAngles::FOLDED,
            Slot::Start => self.p.start.angles[i],
        }
    }

    /// The pose of robot `i` in `slot`.
    fn pose_in(&self, i: usize, slot: Slot) -> Pose {
        match slot {
            Slot::Target { cand, reach } => self.p.candidates[i][cand].poses[reach],
            Slot::Folded => self.p.plane.pose(i, JointAngles::FOLDED),
            Slot::Start => self.p.plane.pose(i, self.p.start.angles[i]),
        }
    }

    /// Puts robot `i` in `slot`; returns the slot it had.
    fn put(&mut self, i: usize, slot: Slot) -> Slot {
        self.poses[i] = self.pose_in(i, slot);
        std::mem::replace(&mut self.slots[i], slot)
    }

    fn parked(&self) -> Slot {
        match self.p.options.park {
            Park::Fold => Slot::Folded,
            Park::Stay => Slot::Start,
        }
    }

    /// The conflict between robots `a` and `b` as they stand, if any.
    fn conflict(&self, a: usize, b: usize) -> Option<Conflict> {
        self.conflict_with(a, &self.poses[a], b)
    }

    /// The conflict robot `a` at `pose_a` would have with robot `b` as it
    /// stands (robot `a`'s slot says whether it counts as assigned).
    fn conflict_with(&self, a: usize, pose_a: &Pose, b: usize) -> Option<Conflict> {
        let plane = self.p.plane;
        let pose_b = &self.poses[b];
        let buffers = 2.0 * plane.geometry.collision_buffer_mm + REST_CLEARANCE_MM;
        if segment_distance(pose_a.segment, pose_b.segment) < buffers {
            return Some(Conflict::Collision {
                with: plane.robots[b].id,
            });
        }
        let assigned = |i: usize| matches!(self.slots[i], Slot::Target { .. });
        let both_assigned = assigned(a) && assigned(b);
        if both_assigned && self.p.options.envelope_mm > 0.0 && plane.adjacent(a).contains(&b) {
            let distance_mm = pose_a.fibre.distance(pose_b.fibre);
            if distance_mm < self.p.options.envelope_mm {
                return Some(Conflict::Envelope {
                    with: plane.robots[b].id,
                    distance_mm,
                });
            }
        }
        None
    }

    /// Whether robot `i` in `slot` would conflict with nothing as the others
    /// stand.
    fn clear(&mut self, i: usize, slot: Slot) -> bool {
        let before = std::mem::replace(&mut self.slots[i], slot);
        let pose = self.pose_in(i, slot);
        let plane = self.p.plane;
        // Reaches are clear of obstacles by construction; parked slots are not.
        let obstacles_clear = matches!(slot, Slot::Target { .. })
            || crate::reachability::clear_of_obstacles(plane, self.p.start, i, self.angles(i));
        let clear = obstacles_clear
            && plane
                .neighbours(i)
                .iter()
                .all(|&k| self.conflict_with(i, &pose, k).is_none());
        self.slots[i] = before;
        clear
    }

    /// The value of robot `i`'s target, for choosing who gives up: higher
    /// priority, then lower effort, then lower index wins.
    fn keeps_over(&self, a: usize, b: usize) -> bool {
        let value = |i: usize| match self.slots[i] {
            Slot::Target { cand, .. } => {
                let c = &self.p.candidates[i][cand];
                (self.p.targets[c.target].priority, -c.effort_s)
            }
            _ => (f64::NEG_INFINITY, 0.0),
        };
        let (va, vb) = (value(a), value(b));
        va.0 > vb.0 || (va.0 == vb.0 && (va.1 > vb.1 || (va.1 == vb.1 && a < b)))
    }

    /// Resolves the conflict between `a` and `b`; records a target given up.
    fn resolve(&mut self, a: usize, b: usize, conflict: Conflict, given_up: &mut Vec<GivenUp>) {
        for r in [a, b] {
            if let Slot::Target { cand, .. } = self.slots[r] {
                self.struck.push((r, self.p.candidates[r][cand].target));
            }
        }
        if matches!(conflict, Conflict::Collision { .. }) {
            // The other elbow branch keeps the target.
            for r in [a, b] {
                if let Slot::Target { cand, reach } = self.slots[r] {
                    for other in 0..self.p.candidates[r][cand].reaches.len() {
                        let slot = Slot::Target { cand, reach: other };
                        if other != reach && self.clear(r, slot) {
                            self.put(r, slot);
                            return;
                        }
                    }
                }
            }
        }
        // A folded robot in the way may stay where it started instead.
        for r in [a, b] {
            if self.slots[r] == Slot::Folded && self.clear(r, Slot::Start) {
                self.put(r, Slot::Start);
                return;
            }
        }
        let assigned = |s: Slot| matches!(s, Slot::Target { .. });
        let victim = match (assigned(self.slots[a]), assigned(self.slots[b])) {
            (true, true) if self.keeps_over(a, b) => b,
            (true, true) => a,
            (true, false) => a,
            (false, true) => b,
            (false, false) => {
                // Parked against parked: the start is collision free, so a
                // folded robot going back to its start angles resolves it.
                let r = if self.slots[a] == Slot::Folded { a } else { b };
                self.put(r, Slot::Start);
                return;
            }
        };
        let Slot::Target { cand, .. } = self.slots[victim] else {
            unreachable!("the victim has a target")
        };
        let target = self.p.candidates[victim][cand].target;
        let other = if victim == a { b } else { a };
        let conflict = self.conflict(victim, other).unwrap_or(conflict);
        given_up.push(GivenUp {
            target,
            target_id: self.p.targets[target].id,
            robot: self.p.plane.robots[victim].id,
            conflict,
        });
        self.put(victim, self.parked());
    }
}

impl State<'_, '_> {
    /// The robot holding each target.
    fn holders(&self) -> Vec<Option<usize>> {
        let mut holder = vec![None; self.p.targets.len()];
        for (i, slot) in self.slots.iter().enumerate() {
            if let Slot::Target { cand, .. } = *slot {
                holder[self.p.candidates[i][cand].target] = Some(i);
            }
        }
        holder
    }

    /// Robot `i`'s candidates, cheapest first.
    fn cheapest_first(&self, i: usize) -> Vec<usize> {
        let cs = &self.p.candidates[i];
        let mut order: Vec<usize> = (0..cs.len()).collect();
        order.sort_by(|&a, &b| cs[a].effort_s.total_cmp(&cs[b].effort_s));
        order
    }

    /// Gives parked robots targets, cheapest first, by ejection chains: the
    /// robot takes a target (free, or held by a robot that then moves), and
    /// each robot in its way (at most [`CHAIN_WIDTH`]) moves to another target
    /// the same way, at most [`CHAIN_DEPTH`] moves deep. A chain is kept only
    /// when every robot in it ends with a target and no conflict, so each
    /// success adds one target. What repair took from one robot often suits a
    /// neighbour once its own neighbours shift.
    ///
    /// Only robots near the targets given up try, and only until as many
    /// targets are back as were given up: the matching's count is the most
    /// any chain can reach, so past it every search would fail.
    fn fill(&mut self, given_up: &[GivenUp]) -> usize {
        let p = self.p;
        let mut lost = given_up.len();
        let near_mm = (CHAIN_DEPTH + 1) as f64 * 2.0 * p.plane.geometry.max_reach_mm();
        let spots: Vec<glam::DVec2> = given_up.iter().map(|g| p.targets[g.target].pos).collect();
        let mut chain = Chain {
            holder: self.holders(),
            journal: Vec::new(),
            holder_journal: Vec::new(),
            locked: Vec::new(),
        };
        for q in 0..self.slots.len() {
            if lost == 0 {
                break;
            }
            let base = p.plane.robots[q].base;
            if matches!(self.slots[q], Slot::Target { .. })
                || !p.plane.robots[q].enabled
                || spots.iter().all(|s| s.distance(base) > near_mm)
            {
                continue;
            }
            chain.locked = vec![q];
            for cand in self.cheapest_first(q) {
                chain.journal.clear();
                chain.holder_journal.clear();
                if self.place(q, cand, CHAIN_DEPTH, &mut chain) {
                    lost -= 1;
                    break;
                }
            }
        }
        lost
    }

    /// Sets robot `i`'s slot, keeping the chain's holders and journals.
    fn set(&mut self, i: usize, slot: Slot, chain: &mut Chain) {
        let old = self.put(i, slot);
        chain.journal.push((i, old));
        if let Slot::Target { cand, .. } = old {
            let t = self.p.candidates[i][cand].target;
            if chain.holder[t] == Some(i) {
                chain.hold(t, None);
            }
        }
        if let Slot::Target { cand, .. } = slot {
            chain.hold(self.p.candidates[i][cand].target, Some(i));
        }
    }

    /// Undoes the chain's moves back to `mark`.
    fn rollback(&mut self, mark: (usize, usize), chain: &mut Chain) {
        while chain.journal.len() > mark.0 {
            let (i, old) = chain.journal.pop().expect("above the mark");
            self.put(i, old);
        }
        while chain.holder_journal.len() > mark.1 {
            let (t, old) = chain.holder_journal.pop().expect("above the mark");
            chain.holder[t] = old;
        }
    }

    /// Puts robot `q` on candidate `cand`, moving the robots in its way;
    /// undoes everything it did on failure.
    fn place(&mut self, q: usize, cand: usize, depth: usize, chain: &mut Chain) -> bool {
        let p = self.p;
        let plane = p.plane;
        let t = p.candidates[q][cand].target;
        for reach in 0..p.candidates[q][cand].reaches.len() {
            let pose = p.candidates[q][cand].poses[reach];
            let mark = (chain.journal.len(), chain.holder_journal.len());
            let lock_len = chain.locked.len();
            let holder = chain.holder[t].filter(|&r| r != q);
            self.set(q, Slot::Target { cand, reach }, chain);
            let mut blockers: Vec<usize> = holder.into_iter().collect();
            for &k in plane.neighbours(q) {
                if !blockers.contains(&k) && self.conflict_with(q, &pose, k).is_some() {
                    blockers.push(k);
                }
            }
            let movable = blockers.len() <= CHAIN_WIDTH
                && (depth > 0 || blockers.is_empty())
                && blockers.iter().all(|&b| {
                    matches!(self.slots[b], Slot::Target { .. }) && !chain.locked.contains(&b)
                });
            if movable {
                let parked = self.parked();
                for &b in &blockers {
                    self.set(b, parked, chain);
                }
                chain.locked.extend(&blockers);
                let all_placed = blockers.iter().all(|&b| {
                    self.cheapest_first(b)
                        .into_iter()
                        .filter(|&c| p.candidates[b][c].target != t)
                        .any(|c| self.place(b, c, depth - 1, chain))
                });
                if all_placed {
                    return true;
                }
            }
            chain.locked.truncate(lock_len);
            self.rollback(mark, chain);
        }
        false
    }
}

impl Chain {
    /// Records that target `t` is held by `robot`.
    fn hold(&mut self, t: usize, robot: Option<usize>) {
        self.holder_journal.push((t, self.holder[t]));
        self.holder[t] = robot;
    }
}

/// The bookkeeping of one ejection chain.
struct Chain {
    /// The robot holding each target.
    holder: Vec<Option<usize>>,
    /// Every slot change, with the slot before, to undo a failed chain.
    journal: Vec<(usize, Slot)>,
    /// Every holder change, with the holder before.
    holder_journal: Vec<(usize, Option<usize>)>,
    /// Robots already moved by the chain: not to be pushed again.
    locked: Vec<usize>,
}

impl Outcome {
    /// How good the outcome is, to compare rounds: targets kept, then their
    /// priority in thousandths, then least total effort in microseconds (the
    /// matching's own resolution, so ties compare equal).
    pub fn value(&self, targets: &[crate::targets::Target]) -> (usize, i64, i64) {
        let kept = self.robots.iter().filter_map(|r| r.target);
        let priority: f64 = kept.clone().map(|t| targets[t].priority).sum();
        let effort: f64 = self.robots.iter().map(|r| r.effort_s).sum();
        (
            kept.count(),
            (priority * 1000.0).round() as i64,
            -(effort * 1e6).round() as i64,
        )
    }
}

/// Repairs the strategy's choice into a conflict-free assignment.
pub(crate) fn repair(p: &Problem, choice: Choice) -> Outcome {
    let plane = p.plane;
    let matched = choice
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.map(|c| (i, p.candidates[i][c].target)))
        .collect();
    let mut state = State {
        p,
        slots: Vec::new(),
        poses: Vec::new(),
        struck: Vec::new(),
    };
    state.slots = (0..plane.len())
        .map(|i| match choice[i] {
            Some(cand) => Slot::Target { cand, reach: 0 },
            None if plane.robots[i].enabled => state.parked(),
            None => Slot::Start,
        })
        .collect();
    state.poses = (0..plane.len())
        .map(|i| state.pose_in(i, state.slots[i]))
        .collect();
    let mut given_up = Vec::new();
    // Folded robots must clear the fiducials too (targets and starts do).
    for i in 0..plane.len() {
        if state.slots[i] == Slot::Folded
            && !crate::reachability::clear_of_obstacles(plane, p.start, i, JointAngles::FOLDED)
        {
            state.put(i, Slot::Start);
        }
    }
    // Each resolution lowers (targets kept, robots folded, conflicts) in
    // lexicographic order, so the passes end.
    loop {
        let mut changed = false;
        for &(a, b) in plane.robot_pairs() {
            if let Some(conflict) = state.conflict(a, b) {
                state.resolve(a, b, conflict, &mut given_up);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let lost = state.fill(&given_up);
    let robots = (0..plane.len())
        .map(|i| {
            let angles = state.angles(i);
            let target = match state.slots[i] {
                Slot::Target { cand, .. } => Some(p.candidates[i][cand].target),
                _ => None,
            };
            RobotAssignment {
                target,
                angles,
                effort_s: plane.geometry.move_time_s(p.start.angles[i], angles),
            }
        })
        .collect();
    Outcome {
        robots,
        given_up,
        lost,
        matched,
        struck: state.struck,
    }
}
