//! Experiment scenarios: from a focal plane, a target distribution and a
//! seed, a start configuration and one target per working robot such that a
//! complete, collision-free assignment exists.
//!
//! The paper draws targets "whose projections are in the area of the test
//! plane" and keeps the reachable ones. We draw, robot by robot in a seeded
//! random order, points of the distribution restricted to that robot's patrol
//! disc (the distribution used as a mask, as the paper does with its
//! catalog), and keep the first point the robot reaches with its arm at least
//! [`REST_CLEARANCE_MM`] from fiducials, disabled robots and the robots
//! already placed, its fibre at
//! least the envelope from its adjacent robots' fibres. Every other draw is
//! counted as rejected. Placing each robot against all earlier ones makes the
//! identity assignment complete and collision free by construction; the
//! targets are then shuffled so that their order says nothing of it.

use glam::DVec2;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::assignment::DEFAULT_ENVELOPE_MM;
use crate::collision::REST_CLEARANCE_MM;
use crate::focal_plane::{Configuration, FocalPlane};
use crate::kinematics::Branch;
use crate::robot::JointAngles;
use crate::targets::{Distribution, Target};

/// Where the robots start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StartKind {
    /// Every robot folded (the paper's two-phase start).
    Folded,
    /// The previous observation's configuration: itself a complete,
    /// collision-free configuration drawn from the same distribution.
    #[default]
    Previous,
}

/// What to draw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioSpec {
    /// Where targets fall.
    pub distribution: Distribution,
    /// Where robots start.
    pub start: StartKind,
    /// The seed: the same seed gives the same scenario, natively and in Wasm.
    pub seed: u64,
    /// Smallest distance between adjacent robots' fibres (mm).
    pub envelope_mm: f64,
    /// Draws allowed per robot before giving up.
    pub max_draws_per_robot: u32,
}

impl ScenarioSpec {
    /// The paper's uniform disc through the plane's outermost bases, the
    /// previous observation as start, the default envelope.
    pub fn uniform(plane: &FocalPlane, seed: u64) -> Self {
        Self {
            distribution: Distribution::uniform_for(plane_radius_mm(plane)),
            start: StartKind::Previous,
            seed,
            envelope_mm: DEFAULT_ENVELOPE_MM,
            max_draws_per_robot: 100_000,
        }
    }

    /// As [`ScenarioSpec::uniform`] with the paper's bivariate normal.
    pub fn normal(plane: &FocalPlane, seed: u64) -> Self {
        Self {
            distribution: Distribution::normal_for(plane_radius_mm(plane)),
            ..Self::uniform(plane, seed)
        }
    }
}

/// The largest distance from the origin to a robot's base (mm): 44.8 on the
/// bench, the paper's r_max. A plane whose only robot stands at the origin
/// (`hex:1`) has no such disc; there it is the robot's reach, so that a
/// lone robot's targets are drawn over what it can reach.
pub fn plane_radius_mm(plane: &FocalPlane) -> f64 {
    let radius = plane
        .robots
        .iter()
        .map(|r| r.base.length())
        .fold(0.0, f64::max);
    if radius > 0.0 {
        radius
    } else {
        plane.geometry.max_reach_mm()
    }
}

/// A drawn scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// The spec it was drawn from.
    pub spec: ScenarioSpec,
    /// Where the robots start (plane order).
    pub start: Configuration,
    /// One target per working robot, shuffled, ids 1..=n.
    pub targets: Vec<Target>,
    /// Draws made in all.
    pub draws: u64,
    /// Draws rejected (outside the distribution's mask, unreachable, or in
    /// conflict with robots already placed).
    pub rejected_draws: u64,
}

/// Why a scenario could not be drawn.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum ScenarioError {
    /// The distribution's parameters are unusable.
    #[error("bad distribution: {0}")]
    Distribution(String),
    /// A robot found no acceptable target within the allowed draws.
    #[error(
        "robot {robot}: no acceptable target in {draws} draws (is its patrol zone inside the distribution?)"
    )]
    NoTarget {
        /// Positioner id.
        robot: u32,
        /// Draws made for it.
        draws: u32,
    },
    /// The envelope is negative or not a number.
    #[error("envelope_mm must be zero or more, got {0}")]
    BadEnvelope(f64),
}

impl Scenario {
    /// Draws a scenario.
    pub fn generate(plane: &FocalPlane, spec: &ScenarioSpec) -> Result<Self, ScenarioError> {
        spec.distribution
            .validate()
            .map_err(ScenarioError::Distribution)?;
        if !(spec.envelope_mm.is_finite() && spec.envelope_mm >= 0.0) {
            return Err(ScenarioError::BadEnvelope(spec.envelope_mm));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let mut counts = (0u64, 0u64);
        let folded = Configuration::folded(plane.len());
        let start = match spec.start {
            StartKind::Folded => folded,
            StartKind::Previous => {
                let (_, angles) =
                    draw_configuration(plane, &folded, true, spec, &mut rng, &mut counts)?;
                Configuration { angles }
            }
        };
        let (points, _) = draw_configuration(plane, &start, false, spec, &mut rng, &mut counts)?;
        let mut points: Vec<DVec2> = points.into_iter().flatten().collect();
        points.shuffle(&mut rng);
        let targets = points
            .into_iter()
            .enumerate()
            .map(|(k, p)| Target::at(k as u64 + 1, p))
            .collect();
        Ok(Self {
            spec: *spec,
            start,
            targets,
            draws: counts.0,
            rejected_draws: counts.1,
        })
    }

    /// A 64-bit digest of the start angles and target positions, rounded to
    /// 1e-9 (degrees and mm), to compare scenarios across machines.
    pub fn fingerprint(&self) -> u64 {
        // FNV-1a over the rounded numbers: tiny, stable, no dependency.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |x: f64| {
            for b in ((x * 1e9).round() as i64).to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        };
        for a in &self.start.angles {
            eat(a.alpha);
            eat(a.beta);
        }
        for t in &self.targets {
            eat(t.pos.x);
            eat(t.pos.y);
        }
        h
    }
}

/// How many times a configuration is drawn again, in a new random order,
/// when a robot finds no room among the robots placed before it.
const ATTEMPTS: u32 = 20;

/// Places every robot (every working robot, unless `all`) on a drawn point,
/// the others staying at `base` angles; starts again in a new order when the
/// robots placed first leave one no room. Returns each robot's point (`None`
/// for those that stay) and every robot's angles.
fn draw_configuration(
    plane: &FocalPlane,
    base: &Configuration,
    all: bool,
    spec: &ScenarioSpec,
    rng: &mut ChaCha8Rng,
    counts: &mut (u64, u64),
) -> Result<(Vec<Option<DVec2>>, Vec<JointAngles>), ScenarioError> {
    let mut last = None;
    for _ in 0..ATTEMPTS {
        match draw_once(plane, base, all, spec, rng, counts) {
            Ok(drawn) => return Ok(drawn),
            Err(e) => last = Some(e),
        }
    }
    Err(last.expect("at least one attempt"))
}

/// One attempt of [`draw_configuration`].
fn draw_once(
    plane: &FocalPlane,
    base: &Configuration,
    all: bool,
    spec: &ScenarioSpec,
    rng: &mut ChaCha8Rng,
    counts: &mut (u64, u64),
) -> Result<(Vec<Option<DVec2>>, Vec<JointAngles>), ScenarioError> {
    let g = &plane.geometry;
    let mut angles = base.angles.clone();
    let mut placed: Vec<bool> = plane.robots.iter().map(|r| !(all || r.enabled)).collect();
    let mut points = vec![None; plane.len()];
    let mut order: Vec<usize> = (0..plane.len()).filter(|&i| !placed[i]).collect();
    order.shuffle(rng);
    for i in order {
        let b = plane.robots[i].base;
        let mask = Mask::new(&spec.distribution, b, g.max_reach_mm());
        let mut accepted = None;
        for _ in 0..spec.max_draws_per_robot {
            counts.0 += 1;
            let p = b + g.max_reach_mm() * unit_disc(rng);
            let branches = if rng.random::<bool>() {
                Branch::ALL
            } else {
                [Branch::Right, Branch::Left]
            };
            let found = mask.accepts(p, rng).then(|| {
                branches.into_iter().find_map(|branch| {
                    let a = g.inverse(b, p, branch).ok()?;
                    fits(plane, &angles, &placed, &points, spec.envelope_mm, i, a, p).then_some(a)
                })
            });
            if let Some(Some(a)) = found {
                accepted = Some((p, a));
                break;
            }
            counts.1 += 1;
        }
        let Some((p, a)) = accepted else {
            return Err(ScenarioError::NoTarget {
                robot: plane.robots[i].id,
                draws: spec.max_draws_per_robot,
            });
        };
        angles[i] = a;
        placed[i] = true;
        points[i] = Some(p);
    }
    Ok((points, angles))
}

/// Whether robot `i` at angles `a` (fibre at `p`) clears the fiducials, every
/// robot already placed, and keeps the envelope to adjacent placed fibres.
#[allow(clippy::too_many_arguments)]
fn fits(
    plane: &FocalPlane,
    angles: &[JointAngles],
    placed: &[bool],
    points: &[Option<DVec2>],
    envelope_mm: f64,
    i: usize,
    a: JointAngles,
    p: DVec2,
) -> bool {
    let capsule = plane.capsule(i, a);
    let fiducials_clear = plane
        .fiducials_near(i)
        .iter()
        .all(|&f| capsule.clearance_to_circle(&plane.fiducials[f].circle) >= REST_CLEARANCE_MM);
    fiducials_clear
        && plane
            .neighbours(i)
            .iter()
            .filter(|&&k| placed[k])
            .all(|&k| capsule.clearance(&plane.capsule(k, angles[k])) >= REST_CLEARANCE_MM)
        && plane
            .adjacent(i)
            .iter()
            .filter_map(|&k| points[k])
            .all(|q| q.distance(p) >= envelope_mm)
}

/// A point uniform on the unit disc, by rejection from the square (exact,
/// and free of transcendental functions, so identical on every platform).
fn unit_disc(rng: &mut ChaCha8Rng) -> DVec2 {
    loop {
        let p = DVec2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        if p.length_squared() <= 1.0 {
            return p;
        }
    }
}

/// The distribution restricted to one patrol disc, as an acceptance test on
/// points drawn uniformly in the disc (rejection sampling).
struct Mask {
    distribution: Distribution,
    /// For the normal: a lower bound of the quadratic form over the disc, so
    /// that the acceptance ratio never exceeds 1.
    q_min: f64,
}

impl Mask {
    fn new(distribution: &Distribution, centre: DVec2, radius: f64) -> Self {
        let q_min = match *distribution {
            Distribution::Uniform { .. } => 0.0,
            Distribution::Normal { scale_mm, rho } => {
                // q(p) = p' S^-1 p / s^2 with S = [[1, rho], [rho, 1]], whose
                // inverse has smallest eigenvalue 1 / (1 + |rho|).
                let gap = (centre.length() - radius).max(0.0);
                gap * gap / (scale_mm * scale_mm * (1.0 + rho.abs()))
            }
        };
        Self {
            distribution: *distribution,
            q_min,
        }
    }

    fn accepts(&self, p: DVec2, rng: &mut ChaCha8Rng) -> bool {
        match self.distribution {
            Distribution::Uniform { r_max_mm } => p.length_squared() <= r_max_mm * r_max_mm,
            Distribution::Normal { scale_mm, rho } => {
                let (x, y) = (p.x / scale_mm, p.y / scale_mm);
                let q = (x * x - 2.0 * rho * x * y + y * y) / (1.0 - rho * rho);
                rng.random::<f64>() < libm::exp(-(q - self.q_min) / 2.0)
            }
        }
    }
}
