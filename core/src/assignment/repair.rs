//! Conflict repair after the matching: the final configuration must be
//! collision free, and adjacent assigned fibres at least the envelope apart.

use serde::{Deserialize, Serialize};

use super::heuristics::Choice;
use super::{Park, Problem, RobotAssignment, effort_s};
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
}

impl State<'_, '_> {
    fn angles(&self, i: usize) -> JointAngles {
        match self.slots[i] {
            Slot::Target { cand, reach } => self.p.candidates[i][cand].reaches[reach].angles,
            Slot::Folded => JointAngles::FOLDED,
            Slot::Start => self.p.start.angles[i],
        }
    }

    fn parked(&self) -> Slot {
        match self.p.options.park {
            Park::Fold => Slot::Folded,
            Park::Stay => Slot::Start,
        }
    }

    /// The conflict between robots `a` and `b` as they stand, if any.
    fn conflict(&self, a: usize, b: usize) -> Option<Conflict> {
        self.conflict_with(a, self.angles(a), b)
    }

    /// The conflict robot `a` at `angles` would have with robot `b` as it stands.
    fn conflict_with(&self, a: usize, angles: JointAngles, b: usize) -> Option<Conflict> {
        let plane = self.p.plane;
        let pose_b = plane.pose(b, self.angles(b));
        let capsule_a = plane.capsule(a, angles);
        let capsule_b = crate::collision::Capsule {
            segment: pose_b.segment,
            radius_mm: plane.geometry.collision_buffer_mm,
        };
        if capsule_a.clearance(&capsule_b) < 0.0 {
            return Some(Conflict::Collision {
                with: plane.robots[b].id,
            });
        }
        let assigned = |i: usize| matches!(self.slots[i], Slot::Target { .. });
        let both_assigned = assigned(a) && assigned(b);
        if both_assigned && self.p.options.envelope_mm > 0.0 && plane.adjacent(a).contains(&b) {
            let distance_mm = plane
                .geometry
                .fibre(plane.robots[a].base, angles)
                .distance(pose_b.fibre);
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
        let angles = self.angles(i);
        let plane = self.p.plane;
        let clear = plane
            .neighbours(i)
            .iter()
            .all(|&k| self.conflict_with(i, angles, k).is_none())
            && crate::reachability::clear_of_obstacles(plane, self.p.start, i, angles);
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
        if matches!(conflict, Conflict::Collision { .. }) {
            // The other elbow branch keeps the target.
            for r in [a, b] {
                if let Slot::Target { cand, reach } = self.slots[r] {
                    for other in 0..self.p.candidates[r][cand].reaches.len() {
                        let slot = Slot::Target { cand, reach: other };
                        if other != reach && self.clear(r, slot) {
                            self.slots[r] = slot;
                            return;
                        }
                    }
                }
            }
        }
        // A folded robot in the way may stay where it started instead.
        for r in [a, b] {
            if self.slots[r] == Slot::Folded && self.clear(r, Slot::Start) {
                self.slots[r] = Slot::Start;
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
                self.slots[r] = Slot::Start;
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
        self.slots[victim] = self.parked();
    }
}

/// Repairs the strategy's choice into a conflict-free assignment.
pub(crate) fn repair(p: &Problem, choice: Choice) -> (Vec<RobotAssignment>, Vec<GivenUp>) {
    let plane = p.plane;
    let mut state = State {
        p,
        slots: Vec::new(),
    };
    state.slots = (0..plane.len())
        .map(|i| match choice[i] {
            Some(cand) => Slot::Target { cand, reach: 0 },
            None if plane.robots[i].enabled => state.parked(),
            None => Slot::Start,
        })
        .collect();
    let mut given_up = Vec::new();
    // Folded robots must clear the fiducials too (targets and starts do).
    for i in 0..plane.len() {
        if state.slots[i] == Slot::Folded
            && !crate::reachability::clear_of_obstacles(plane, p.start, i, JointAngles::FOLDED)
        {
            state.slots[i] = Slot::Start;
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
                effort_s: effort_s(&plane.geometry, p.start.angles[i], angles),
            }
        })
        .collect();
    (robots, given_up)
}
