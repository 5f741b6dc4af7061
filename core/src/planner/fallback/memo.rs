//! What a path search saw, so that the next search of the same robot from
//! the same pose can take its answer.
//!
//! The fallback searches a robot's path from the same pose again and again
//! while robots around it move: a retraction tried in other orders, a
//! cluster attempted again after a wave. On `csa plan --layout hex:500
//! --seed 0` 29 % of the cells searched were in searches that gave an
//! earlier one's answer, with some neighbours elsewhere. A search reads a
//! neighbour only through the clearances it works out, and lets it into
//! one only where their capsules' bounding discs come within the search's
//! cap ([`super::search`]); a neighbour that stayed farther outside that
//! bound, at every clearance worked out, than its disc has moved since
//! changes none of them. So where the robot, its pose, the goal, the
//! margin and the absent robots are the same, and every neighbour either
//! stands as it stood or moved less than it stayed clear by (less a
//! rounding hair), the search would work out the same clearances, make
//! the same decisions and give the same answer.
//!
//! An answer is remembered only within one [`super::resolve`]
//! ([`install`]): the plane, its fiducials and the robots' geometry are
//! then fixed.

use std::cell::RefCell;

use glam::DVec2;

use crate::collision::Capsule;
use crate::planner::sampling::HAIR_MM;
use crate::robot::JointAngles;

use super::search::Goal;

/// Searches remembered per robot, the latest: a robot is mostly searched
/// again from its latest pose.
const PER_ROBOT: usize = 2;

/// A capsule's bounding disc, as the search bounds it: its axis' midpoint
/// and half length plus radius (mm).
pub(super) fn disc(c: &Capsule) -> (DVec2, f64) {
    let s = c.segment;
    ((s.a + s.b) * 0.5, 0.5 * (s.b - s.a).length() + c.radius_mm)
}

/// A neighbour as a search saw it.
#[derive(Clone, Copy)]
pub(super) struct Seen {
    /// The robot.
    pub robot: usize,
    /// Its angles (degrees).
    pub angles: JointAngles,
    /// The least, over the clearances the search worked out, of how far
    /// its bounding disc ([`disc`]) stayed outside the bound that lets it
    /// into one (mm); negative where it was let in.
    pub slack_mm: f64,
}

/// What a search was asked.
#[derive(Clone, PartialEq)]
pub(super) struct Question {
    /// The robot searched.
    robot: usize,
    /// Its pose, to the bit.
    from: (u64, u64),
    /// The goal, to the bit.
    goal: GoalBits,
    /// The margin (mm), to the bit.
    margin: u64,
    /// The neighbours left out of it.
    absent: Vec<usize>,
    /// Whether the coarse pre-check ran.
    coarse: bool,
}

impl Question {
    /// Robot `robot`'s search from `from` to `goal`, keeping `margin_mm`
    /// (mm), with `absent` left out and the coarse pre-check run or not.
    pub(super) fn of(
        robot: usize,
        from: JointAngles,
        goal: Goal,
        margin_mm: f64,
        absent: &[usize],
        coarse: bool,
    ) -> Self {
        Self {
            robot,
            from: bits(from),
            goal: goal.into(),
            margin: margin_mm.to_bits(),
            absent: absent.to_vec(),
            coarse,
        }
    }
}

/// A [`Goal`] with its angles as bits, to compare exactly.
#[derive(Clone, Copy, PartialEq)]
enum GoalBits {
    Exact(u64, u64),
    Retracted,
    FoldTowards(u64),
    Partly,
}

impl From<Goal> for GoalBits {
    fn from(goal: Goal) -> Self {
        match goal {
            Goal::Exact(t) => GoalBits::Exact(t.alpha.to_bits(), t.beta.to_bits()),
            Goal::Retracted => GoalBits::Retracted,
            Goal::FoldTowards(alpha) => GoalBits::FoldTowards(alpha.to_bits()),
            Goal::Partly => GoalBits::Partly,
        }
    }
}

/// Angles to the bit.
fn bits(a: JointAngles) -> (u64, u64) {
    (a.alpha.to_bits(), a.beta.to_bits())
}

/// A search's question, what it saw and its answer.
struct Entry {
    question: Question,
    seen: Vec<Seen>,
    answer: Option<Vec<JointAngles>>,
}

std::thread_local! {
    /// Per robot, its latest searches; `None` outside a `resolve`.
    static MEMO: RefCell<Option<Vec<Vec<Entry>>>> = const { RefCell::new(None) };
}

/// Answers are remembered until this is dropped (the memo before it then
/// comes back, for a `resolve` within a `resolve`).
pub(super) struct Installed(Option<Vec<Vec<Entry>>>);

impl Drop for Installed {
    fn drop(&mut self) {
        MEMO.set(self.0.take());
    }
}

/// Remembers answers for a plane of `n` robots, until the guard returned
/// is dropped.
pub(super) fn install(n: usize) -> Installed {
    Installed(MEMO.replace(Some((0..n).map(|_| Vec::new()).collect())))
}

/// The answer of a remembered search that `question` would repeat, the
/// neighbours now as `now` gives their angles; `disc_of` gives a
/// neighbour's bounding disc at angles (asked only of neighbours that
/// moved).
pub(super) fn recall(
    question: &Question,
    now: impl Fn(usize) -> JointAngles,
    disc_of: impl Fn(usize, JointAngles) -> (DVec2, f64),
) -> Option<Option<Vec<JointAngles>>> {
    MEMO.with_borrow(|memo| {
        let entries = memo.as_ref()?.get(question.robot)?;
        entries
            .iter()
            .rev()
            .find(|e| {
                e.question == *question
                    && e.seen.iter().all(|s| {
                        let angles = now(s.robot);
                        if bits(angles) == bits(s.angles) {
                            return true;
                        }
                        if s.slack_mm <= HAIR_MM {
                            return false;
                        }
                        let (was, then) = disc_of(s.robot, s.angles);
                        let (mid, reach) = disc_of(s.robot, angles);
                        let moved = mid.distance(was) + (reach - then).max(0.0);
                        s.slack_mm - moved > HAIR_MM
                    })
            })
            .map(|e| e.answer.clone())
    })
}

/// Remembers a search's answer, if answers are remembered.
pub(super) fn remember(question: Question, seen: Vec<Seen>, answer: &Option<Vec<JointAngles>>) {
    MEMO.with_borrow_mut(|memo| {
        let Some(entries) = memo.as_mut().and_then(|m| m.get_mut(question.robot)) else {
            return;
        };
        if entries.len() == PER_ROBOT {
            entries.remove(0);
        }
        entries.push(Entry {
            question,
            seen,
            answer: answer.clone(),
        });
    });
}

/// Whether answers are remembered now.
pub(super) fn installed() -> bool {
    MEMO.with_borrow(Option::is_some)
}
