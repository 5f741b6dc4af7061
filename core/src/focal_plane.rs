//! The focal plane: a layout's robots and fiducials with one robot geometry,
//! and the relations the planner needs, who can touch whom and each robot's
//! neighbourhood.
//!
//! Two relations, because the paper's neighbourhood is narrower than the set
//! of robots that can physically collide:
//!
//! - **neighbours** of a robot are the robots whose second-arm capsules can
//!   touch its own for some joint angles (base distance below twice the
//!   capsule's reach plus both buffers). With the bench geometry that is 18
//!   robots inside the lattice: the six adjacent ones, and the twelve of the
//!   next shell, since arms 22.4 mm long on bases 38.8 and 44.8 mm apart can
//!   meet. Safety checks run over these pairs.
//! - the **neighbourhood** of a robot (the paper's N_i, section 2.2 and its
//!   Fig. 4) is the robot and the robots adjacent to it on the lattice
//!   (bases about one pitch apart): 7 robots inside, fewer at the edge. The
//!   cooperative field and the completeness condition work on it.

use std::collections::HashMap;

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::collision::{Capsule, Circle, DEFAULT_FIDUCIAL_RADIUS_MM};
use crate::grid::Grid;
use crate::kinematics::Pose;
use crate::layout::{Layout, Site, SiteKind};
use crate::robot::{JointAngles, RobotGeometry};

/// One astrobot of the focal plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    /// Positioner id, from the layout.
    pub id: u32,
    /// Base position (mm).
    pub base: DVec2,
    /// `false` for a disabled robot: it never moves and is an obstacle.
    pub enabled: bool,
}

/// One fixed fiducial.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fiducial {
    /// Site id, from the layout.
    pub id: u32,
    /// Its collision circle (mm).
    pub circle: Circle,
}

/// Two bodies whose clearance is measured: a pair of robots, or a robot and
/// a fiducial (indices into [`FocalPlane::robots`] and
/// [`FocalPlane::fiducials`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(tag = "with", rename_all = "lowercase")]
pub enum Contact {
    /// Robots `a` and `b`, `a < b`.
    Robots {
        /// Index of the first robot.
        a: usize,
        /// Index of the second robot.
        b: usize,
    },
    /// Robot `robot` and fiducial `fiducial`.
    Fiducial {
        /// Index of the robot.
        robot: usize,
        /// Index of the fiducial.
        fiducial: usize,
    },
}

/// The smallest gap found in a configuration, and where.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// The gap (mm); negative when two bodies overlap.
    pub clearance_mm: f64,
    /// Where it was found; `None` when nothing can touch anything.
    pub contact: Option<Contact>,
}

/// The joint angles of every robot, in [`FocalPlane::robots`] order (degrees).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Configuration {
    /// One entry per robot.
    pub angles: Vec<JointAngles>,
}

impl Configuration {
    /// Every one of `n` robots folded (alpha 0, beta 180 degrees).
    pub fn folded(n: usize) -> Self {
        Self {
            angles: vec![JointAngles::FOLDED; n],
        }
    }
}

/// Why a configuration cannot be used on a plane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ConfigurationProblem {
    /// It does not have one angle pair per robot.
    Length {
        /// Robots on the plane.
        expected: usize,
        /// Entries in the configuration.
        found: usize,
    },
    /// A robot's angles are not finite or outside the joint ranges.
    Angles {
        /// Positioner id.
        robot: u32,
        /// Alpha (deg).
        alpha: f64,
        /// Beta (deg).
        beta: f64,
    },
    /// Two robots, or a robot and a fiducial, overlap; in words.
    Collides(String),
}

/// Robots, fiducials and geometry of one focal plane, with its neighbour
/// relations precomputed. It serialises as its layout and geometry, from
/// which everything else is derived again.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(from = "PlaneSpec", into = "PlaneSpec")]
pub struct FocalPlane {
    /// The robot geometry shared by every robot.
    pub geometry: RobotGeometry,
    /// Robots (working and disabled), in layout order.
    pub robots: Vec<Robot>,
    /// Fixed fiducials, in layout order.
    pub fiducials: Vec<Fiducial>,
    neighbours: Vec<Vec<usize>>,
    adjacent: Vec<Vec<usize>>,
    fiducials_near: Vec<Vec<usize>>,
    robot_pairs: Vec<(usize, usize)>,
    index_of: HashMap<u32, usize>,
    grid: Grid,
}

/// What a [`FocalPlane`] is made from: its serialised form.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlaneSpec {
    /// The sites.
    pub layout: Layout,
    /// The robots' geometry.
    pub geometry: RobotGeometry,
}

impl From<PlaneSpec> for FocalPlane {
    fn from(spec: PlaneSpec) -> Self {
        FocalPlane::new(&spec.layout, spec.geometry)
    }
}

impl From<FocalPlane> for PlaneSpec {
    fn from(plane: FocalPlane) -> Self {
        PlaneSpec {
            layout: plane.layout(),
            geometry: plane.geometry,
        }
    }
}

impl PartialEq for FocalPlane {
    fn eq(&self, other: &Self) -> bool {
        self.geometry == other.geometry
            && self.robots == other.robots
            && self.fiducials == other.fiducials
    }
}

/// Bases closer than this many pitches are adjacent: halfway between the
/// first lattice shell (1 pitch) and the second (sqrt 3 pitches), so that
/// irregular real planes still get their adjacency right.
const ADJACENT_PITCHES: f64 = (1.0 + 1.732_050_807_568_877_2) / 2.0;

impl FocalPlane {
    /// The focal plane of `layout` populated with robots of `geometry`, the
    /// fiducials with the default 1.5 mm radius.
    pub fn new(layout: &Layout, geometry: RobotGeometry) -> Self {
        let mut robots = Vec::new();
        let mut fiducials = Vec::new();
        for site in &layout.sites {
            match site.kind {
                SiteKind::Robot | SiteKind::Disabled => robots.push(Robot {
                    id: site.id,
                    base: site.pos,
                    enabled: site.kind == SiteKind::Robot,
                }),
                SiteKind::Fiducial => fiducials.push(Fiducial {
                    id: site.id,
                    circle: Circle {
                        centre: site.pos,
                        radius_mm: DEFAULT_FIDUCIAL_RADIUS_MM,
                    },
                }),
            }
        }
        let reach = geometry.max_segment_extent_mm() + geometry.collision_buffer_mm;
        let touch_mm = 2.0 * reach;
        let adjacent_mm = ADJACENT_PITCHES * geometry.pitch_mm;
        let bases: Vec<DVec2> = robots.iter().map(|r| r.base).collect();
        // One grid serves every query below: each looks no farther than this.
        let grid = Grid::new(&bases, touch_mm.max(adjacent_mm));

        let n = robots.len();
        let mut neighbours = vec![Vec::new(); n];
        let mut adjacent = vec![Vec::new(); n];
        let mut robot_pairs = Vec::new();
        for i in 0..n {
            for j in grid.near(bases[i]) {
                if j == i {
                    continue;
                }
                let d = bases[i].distance(bases[j]);
                if d < touch_mm {
                    neighbours[i].push(j);
                    if i < j {
                        robot_pairs.push((i, j));
                    }
                }
                if d < adjacent_mm {
                    adjacent[i].push(j);
                }
            }
            neighbours[i].sort_unstable();
            adjacent[i].sort_unstable();
        }
        robot_pairs.sort_unstable();

        let mut fiducials_near = vec![Vec::new(); n];
        for (f, fid) in fiducials.iter().enumerate() {
            let limit = reach + fid.circle.radius_mm;
            for i in grid.near(fid.circle.centre) {
                if bases[i].distance(fid.circle.centre) < limit {
                    fiducials_near[i].push(f);
                }
            }
        }
        let index_of = robots.iter().enumerate().map(|(i, r)| (r.id, i)).collect();
        Self {
            geometry,
            robots,
            fiducials,
            neighbours,
            adjacent,
            fiducials_near,
            robot_pairs,
            index_of,
            grid,
        }
    }

    /// The layout this plane was made from: robots (disabled ones marked),
    /// then fiducials.
    pub fn layout(&self) -> Layout {
        let robots = self.robots.iter().map(|r| Site {
            id: r.id,
            pos: r.base,
            kind: if r.enabled {
                SiteKind::Robot
            } else {
                SiteKind::Disabled
            },
        });
        let fiducials = self.fiducials.iter().map(|f| Site {
            id: f.id,
            pos: f.circle.centre,
            kind: SiteKind::Fiducial,
        });
        Layout {
            sites: robots.chain(fiducials).collect(),
        }
    }

    /// Robots whose base lies within `radius_mm` of `point` (indices, in no
    /// particular order).
    ///
    /// # Panics
    /// When `radius_mm` exceeds twice the robots' reach: the lookup grid is
    /// built for queries up to that size.
    pub fn robots_within(&self, point: DVec2, radius_mm: f64) -> impl Iterator<Item = usize> + '_ {
        assert!(
            radius_mm <= self.grid.cell_mm,
            "query radius {radius_mm} mm exceeds the grid"
        );
        let r2 = radius_mm * radius_mm;
        self.grid
            .near(point)
            .filter(move |&i| self.robots[i].base.distance_squared(point) <= r2)
    }

    /// The paper's bench: 19 robots with the bench geometry.
    pub fn bench19() -> Self {
        Self::new(&Layout::bench19(), RobotGeometry::paper_bench())
    }

    /// The number of robots (working and disabled).
    pub fn len(&self) -> usize {
        self.robots.len()
    }

    /// Whether the plane has no robot.
    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// The index of the robot with this positioner id.
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.index_of.get(&id).copied()
    }

    /// Robots whose arms can touch robot `i`'s (indices, ascending).
    pub fn neighbours(&self, i: usize) -> &[usize] {
        &self.neighbours[i]
    }

    /// Robots adjacent to robot `i` on the lattice (indices, ascending).
    pub fn adjacent(&self, i: usize) -> &[usize] {
        &self.adjacent[i]
    }

    /// The paper's neighbourhood of robot `i`: itself first, then its
    /// adjacent robots.
    pub fn neighbourhood(&self, i: usize) -> Vec<usize> {
        std::iter::once(i)
            .chain(self.adjacent[i].iter().copied())
            .collect()
    }

    /// Whether robot `i`'s neighbourhood is full (itself and six around it).
    pub fn is_full_neighbourhood(&self, i: usize) -> bool {
        self.adjacent[i].len() == 6
    }

    /// Fiducials that robot `i`'s arm can touch (indices).
    pub fn fiducials_near(&self, i: usize) -> &[usize] {
        &self.fiducials_near[i]
    }

    /// Every pair of robots that can touch, `(a, b)` with `a < b`, sorted.
    pub fn robot_pairs(&self) -> &[(usize, usize)] {
        &self.robot_pairs
    }

    /// Robot `i`'s pose at the given joint angles.
    #[inline]
    pub fn pose(&self, i: usize, angles: JointAngles) -> Pose {
        self.geometry.pose(self.robots[i].base, angles)
    }

    /// Robot `i`'s collision capsule at the given joint angles.
    #[inline]
    pub fn capsule(&self, i: usize, angles: JointAngles) -> Capsule {
        Capsule {
            segment: self.pose(i, angles).segment,
            radius_mm: self.geometry.collision_buffer_mm,
        }
    }

    /// The smallest clearance of a configuration over every robot pair that
    /// can touch and every robot-fiducial pair, and where it is.
    ///
    /// # Panics
    /// When `config` does not have one entry per robot.
    pub fn min_clearance(&self, config: &Configuration) -> Clearance {
        assert_eq!(config.angles.len(), self.len(), "one angle pair per robot");
        let capsules: Vec<Capsule> = (0..self.len())
            .map(|i| self.capsule(i, config.angles[i]))
            .collect();
        let mut best = Clearance {
            clearance_mm: f64::INFINITY,
            contact: None,
        };
        let mut consider = |clearance_mm: f64, contact: Contact| {
            if clearance_mm < best.clearance_mm {
                best = Clearance {
                    clearance_mm,
                    contact: Some(contact),
                };
            }
        };
        for &(a, b) in &self.robot_pairs {
            consider(
                capsules[a].clearance(&capsules[b]),
                Contact::Robots { a, b },
            );
        }
        for (robot, capsule) in capsules.iter().enumerate() {
            for &fiducial in &self.fiducials_near[robot] {
                consider(
                    capsule.clearance_to_circle(&self.fiducials[fiducial].circle),
                    Contact::Fiducial { robot, fiducial },
                );
            }
        }
        best
    }

    /// Whether `config` has one finite, in-range angle pair per robot and
    /// no overlap; the first problem found when not.
    pub fn check_configuration(&self, config: &Configuration) -> Result<(), ConfigurationProblem> {
        if config.angles.len() != self.len() {
            return Err(ConfigurationProblem::Length {
                expected: self.len(),
                found: config.angles.len(),
            });
        }
        if let Some((r, a)) = self
            .robots
            .iter()
            .zip(&config.angles)
            .find(|(_, a)| !(a.is_finite() && self.geometry.in_joint_ranges(**a)))
        {
            return Err(ConfigurationProblem::Angles {
                robot: r.id,
                alpha: a.alpha,
                beta: a.beta,
            });
        }
        match self.collisions(config).first() {
            Some(contact) => Err(ConfigurationProblem::Collides(self.describe(*contact))),
            None => Ok(()),
        }
    }

    /// A contact in words, with positioner and fiducial ids.
    pub fn describe(&self, contact: Contact) -> String {
        match contact {
            Contact::Robots { a, b } => {
                format!("robots {} and {}", self.robots[a].id, self.robots[b].id)
            }
            Contact::Fiducial { robot, fiducial } => format!(
                "robot {} and fiducial {}",
                self.robots[robot].id, self.fiducials[fiducial].id
            ),
        }
    }

    /// Every contact whose clearance is negative in this configuration.
    pub fn collisions(&self, config: &Configuration) -> Vec<Contact> {
        assert_eq!(config.angles.len(), self.len(), "one angle pair per robot");
        let capsules: Vec<Capsule> = (0..self.len())
            .map(|i| self.capsule(i, config.angles[i]))
            .collect();
        let robots = self
            .robot_pairs
            .iter()
            .filter(|&&(a, b)| capsules[a].clearance(&capsules[b]) < 0.0)
            .map(|&(a, b)| Contact::Robots { a, b });
        let fiducials = capsules.iter().enumerate().flat_map(|(robot, capsule)| {
            self.fiducials_near[robot]
                .iter()
                .filter(move |&&f| capsule.clearance_to_circle(&self.fiducials[f].circle) < 0.0)
                .map(move |&fiducial| Contact::Fiducial { robot, fiducial })
        });
        robots.chain(fiducials).collect()
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    #[test]
    fn bench_neighbourhoods_match_the_paper() {
        let plane = FocalPlane::bench19();
        let sizes: Vec<usize> = (0..19).map(|i| plane.neighbourhood(i).len()).collect();
        // Centre and ring 1: full neighbourhoods of 7.
        assert!(sizes[..7].iter().all(|&s| s == 7), "{sizes:?}");
        assert_eq!(sizes.iter().filter(|&&s| s == 7).count(), 7);
        // Ring 2: six corners with 3 adjacent robots, six edges with 4.
        assert_eq!(sizes.iter().filter(|&&s| s == 4).count(), 6);
        assert_eq!(sizes.iter().filter(|&&s| s == 5).count(), 6);
        let adjacent_pairs: usize = (0..19).map(|i| plane.adjacent(i).len()).sum::<usize>() / 2;
        assert_eq!(adjacent_pairs, 42);
    }

    #[test]
    fn bench_neighbours_include_the_second_shell() {
        let plane = FocalPlane::bench19();
        // The centre can touch every other robot of the bench.
        assert_eq!(plane.neighbours(0).len(), 18);
        // Pairs: 42 adjacent (22.4 mm), 30 at 38.8 mm, 24 at 44.8 mm... the
        // exact split is checked against a brute force instead.
        let g = &plane.geometry;
        let touch = 2.0 * (g.max_segment_extent_mm() + g.collision_buffer_mm);
        let mut brute = 0;
        for a in 0..19 {
            for b in a + 1..19 {
                if plane.robots[a].base.distance(plane.robots[b].base) < touch {
                    brute += 1;
                }
            }
        }
        assert_eq!(plane.robot_pairs().len(), brute);
        for &(a, b) in plane.robot_pairs() {
            assert!(plane.neighbours(a).contains(&b) && plane.neighbours(b).contains(&a));
        }
    }

    #[test]
    fn folded_bench_is_collision_free() {
        let plane = FocalPlane::bench19();
        let folded = Configuration::folded(19);
        let c = plane.min_clearance(&folded);
        // Folded arms lie along x from base - 7.6 to base + 7.4 mm, so two
        // robots of one row leave 22.4 - 15 mm between arms, less both buffers.
        assert!((c.clearance_mm - 3.4).abs() < 1e-9, "{c:?}");
        assert!(plane.collisions(&folded).is_empty());
    }

    #[test]
    fn colliding_pair_is_found() {
        let plane = FocalPlane::bench19();
        let mut config = Configuration::folded(19);
        // Robot 1 (centre) and robot 2 (at +x) both reach for the midpoint.
        config.angles[0] = JointAngles::new(0.0, 0.0);
        config.angles[1] = JointAngles::new(180.0, 0.0);
        let c = plane.min_clearance(&config);
        assert!(c.clearance_mm < 0.0);
        assert_eq!(c.contact, Some(Contact::Robots { a: 0, b: 1 }));
        assert_eq!(
            plane.collisions(&config),
            vec![Contact::Robots { a: 0, b: 1 }]
        );
    }

    #[test]
    fn fiducials_and_disabled_robots() {
        let layout = Layout::bench19()
            .with_kind(&[2], SiteKind::Fiducial)
            .unwrap()
            .with_kind(&[3], SiteKind::Disabled)
            .unwrap();
        let plane = FocalPlane::new(&layout, RobotGeometry::paper_bench());
        assert_eq!(plane.len(), 18);
        assert_eq!(plane.fiducials.len(), 1);
        assert!(!plane.robots[plane.index_of(3).unwrap()].enabled);
        let centre = plane.index_of(1).unwrap();
        assert!(plane.fiducials_near(centre).contains(&0));
        let mut config = Configuration::folded(18);
        config.angles[centre] = JointAngles::new(0.0, 0.0);
        let c = plane.min_clearance(&config);
        assert!(c.clearance_mm < 0.0);
        assert_eq!(
            c.contact,
            Some(Contact::Fiducial {
                robot: centre,
                fiducial: 0
            })
        );
    }
}
