//! # csa-core
//!
//! The completeness seeker algorithm (CSA) for astrobots, after Macktoobian et
//! al., "Experimental evaluation of complete safe coordination of astrobots
//! for SDSS-V" (Experimental Astronomy, 2020). Pure Rust with no I/O and no
//! threads, so the same code runs natively, in the gateway, and in the
//! browser as WebAssembly.
//!
//! The modules follow the paper:
//!
//! - [`robot`]: the astrobot, its arms, joint ranges and speeds (Table 1).
//! - [`kinematics`]: eq. 1, its inverse with both elbow branches, the Jacobian.
//! - [`collision`]: the second arm as a capsule, fiducials, exact distances.
//! - [`layout`]: focal-plane layouts, the hex lattice, the layout file.
//! - [`focal_plane`]: robots with their neighbours and neighbourhoods
//!   (section 2.2, Fig. 4), configurations and their clearance.
//! - [`targets`]: the paper's target distributions (section 3.3) and sky
//!   catalogs projected onto the focal plane.
//! - [`reachability`]: which robots can put their fibre on which target.
//! - [`assignment`]: the optimal target assignment and the paper's
//!   heuristics, with conflict repair.
//! - [`scenario`]: reproducible experiment scenarios from a seed.
//! - [`planner`]: coordination by cooperative artificial potential fields
//!   (eqs. 2-3), direct or two-phase (section 3.2).
//! - [`trajectory`]: joint paths over time and the controller's JSON.
//! - [`mod@verify`]: safety verification of any trajectory, independent of
//!   the planner.
//! - [`api`]: the gateway's WebSocket messages, shared by the console and
//!   the gateway.
//!
//! Units: millimetres, degrees, seconds.

pub mod api;
pub mod assignment;
pub mod collision;
pub mod focal_plane;
mod grid;
pub mod kinematics;
pub mod layout;
pub mod planner;
pub mod reachability;
pub mod robot;
pub mod scenario;
mod table;
pub mod targets;
pub mod trajectory;
pub mod verify;

pub use assignment::{
    Assignment, AssignmentError, AssignmentOptions, Park, Strategy, assign, assign_avoiding,
};
pub use collision::{Capsule, Circle, Segment};
pub use focal_plane::{
    Clearance, Configuration, ConfigurationProblem, Contact, Fiducial, FocalPlane, Robot,
};
pub use kinematics::{Branch, IkError, Pose};
pub use layout::{Layout, LayoutError, LayoutErrorKind, ParseOptions, Site, SiteKind};
pub use planner::{
    CapfParams, Coordination, Outcome, Plan, PlanDocument, PlanError, Progress, Revised, Revision,
    assign_and_plan, plan, plan_observed,
};
pub use reachability::{Reach, ReachOptions, Reachability};
pub use robot::{JointAngles, JointRange, RobotGeometry};
pub use scenario::{Scenario, ScenarioError, ScenarioSpec, StartKind};
pub use targets::{Catalog, Distribution, Field, PlateScale, Target};
pub use trajectory::{JointPath, RobotTrajectory, Trajectory};
pub use verify::{VerifyOptions, VerifyReport, Violation, verify};
