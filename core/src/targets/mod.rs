//! Targets: where fibres must go, from the paper's random distributions
//! (section 3.3) or from a sky catalog projected onto the focal plane.

pub mod catalog;
pub mod projection;

use glam::DVec2;
use rand::RngExt;
use serde::{Deserialize, Serialize};

pub use self::catalog::{Catalog, CatalogEntry, CatalogError, CatalogErrorKind};
pub use self::projection::{Field, PlateScale};

/// One target on the focal plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// Identifier: the catalog's id, or the draw's index.
    pub id: u64,
    /// Position on the focal plane (mm).
    pub pos: DVec2,
    /// Science priority: higher is more wanted; 1 by default.
    pub priority: f64,
    /// Magnitude from the catalog, if any.
    pub magnitude: Option<f64>,
}

impl Target {
    /// A target of priority 1 at `pos` (mm).
    pub fn at(id: u64, pos: DVec2) -> Self {
        Self {
            id,
            pos,
            priority: 1.0,
            magnitude: None,
        }
    }
}

/// The correlation of the paper's bivariate normal (eq. 6).
pub const PAPER_NORMAL_RHO: f64 = 0.7;

/// A distribution of target positions on the focal plane, centred on the
/// plane's origin (the centre robot's base on a hex lattice).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Distribution {
    /// Uniform on the disc of radius `r_max_mm`: angle ~ U[-pi, pi] and
    /// r^2 ~ U(0, r_max^2), as in the paper (44.8 mm on the bench).
    Uniform {
        /// Radius of the disc (mm).
        r_max_mm: f64,
    },
    /// The paper's bivariate normal (eq. 6): unit variances and correlation
    /// `rho`, scaled by `scale_mm`. The paper does not give the length unit;
    /// `scale_mm` is one standard deviation on each axis (mm).
    Normal {
        /// One standard deviation along x and along y (mm).
        scale_mm: f64,
        /// Correlation of x and y, in (-1, 1); the paper uses 0.7.
        rho: f64,
    },
}

impl Distribution {
    /// The paper's uniform disc through the plane's outermost bases.
    pub fn uniform_for(plane_radius_mm: f64) -> Self {
        Distribution::Uniform {
            r_max_mm: plane_radius_mm,
        }
    }

    /// The paper's bivariate normal, one standard deviation being half the
    /// plane's radius (our default for the unit the paper leaves open: it
    /// puts the outer ring at two standard deviations).
    pub fn normal_for(plane_radius_mm: f64) -> Self {
        Distribution::Normal {
            scale_mm: plane_radius_mm / 2.0,
            rho: PAPER_NORMAL_RHO,
        }
    }

    /// Why the parameters cannot be used, if they cannot.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Distribution::Uniform { r_max_mm } if !(r_max_mm.is_finite() && r_max_mm > 0.0) => Err(
                format!("r_max_mm must be a positive number, got {r_max_mm}"),
            ),
            Distribution::Normal { scale_mm, .. } if !(scale_mm.is_finite() && scale_mm > 0.0) => {
                Err(format!(
                    "scale_mm must be a positive number, got {scale_mm}"
                ))
            }
            Distribution::Normal { rho, .. } if !(rho.is_finite() && rho.abs() < 1.0) => {
                Err(format!("rho must lie strictly between -1 and 1, got {rho}"))
            }
            _ => Ok(()),
        }
    }

    /// One position drawn from the distribution (mm).
    ///
    /// Uses `libm` rather than `std` for the transcendental functions so that
    /// a seed draws the same bits natively and in WebAssembly.
    pub fn sample<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> DVec2 {
        match *self {
            Distribution::Uniform { r_max_mm } => {
                let angle = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                let r = libm::sqrt(rng.random_range(0.0..r_max_mm * r_max_mm));
                DVec2::new(r * libm::cos(angle), r * libm::sin(angle))
            }
            Distribution::Normal { scale_mm, rho } => {
                let (z1, z2) = standard_normal_pair(rng);
                // Cholesky factor of [[1, rho], [rho, 1]].
                let x = z1;
                let y = rho * z1 + libm::sqrt(1.0 - rho * rho) * z2;
                scale_mm * DVec2::new(x, y)
            }
        }
    }
}

/// Two independent standard normal numbers by the Box-Muller transform.
///
/// Written here rather than taken from `rand_distr`: it is three lines, and
/// it must use `libm` so that Wasm and native draw identical numbers.
fn standard_normal_pair<R: rand::Rng + ?Sized>(rng: &mut R) -> (f64, f64) {
    // 1 - U lies in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let r = libm::sqrt(-2.0 * libm::log(u1));
    let t = std::f64::consts::TAU * u2;
    (r * libm::cos(t), r * libm::sin(t))
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn uniform_fills_the_disc_evenly() {
        let d = Distribution::Uniform { r_max_mm: 44.8 };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        let points: Vec<DVec2> = (0..n).map(|_| d.sample(&mut rng)).collect();
        assert!(points.iter().all(|p| p.length() <= 44.8));
        // Uniform in area: half the points inside r_max / sqrt(2).
        let inner = points
            .iter()
            .filter(|p| p.length() < 44.8 / 2f64.sqrt())
            .count();
        let frac = inner as f64 / n as f64;
        assert!((frac - 0.5).abs() < 0.02, "{frac}");
    }

    #[test]
    fn normal_has_the_papers_correlation() {
        let d = Distribution::Normal {
            scale_mm: 10.0,
            rho: PAPER_NORMAL_RHO,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let n = 40_000;
        let points: Vec<DVec2> = (0..n).map(|_| d.sample(&mut rng)).collect();
        let mean = points.iter().copied().sum::<DVec2>() / n as f64;
        let var_x = points.iter().map(|p| (p.x - mean.x).powi(2)).sum::<f64>() / n as f64;
        let var_y = points.iter().map(|p| (p.y - mean.y).powi(2)).sum::<f64>() / n as f64;
        let cov = points
            .iter()
            .map(|p| (p.x - mean.x) * (p.y - mean.y))
            .sum::<f64>()
            / n as f64;
        let corr = cov / (var_x * var_y).sqrt();
        assert!(mean.length() < 0.3, "{mean}");
        assert!((var_x.sqrt() - 10.0).abs() < 0.2 && (var_y.sqrt() - 10.0).abs() < 0.2);
        assert!((corr - 0.7).abs() < 0.02, "{corr}");
    }

    #[test]
    fn bad_parameters_are_named() {
        assert!(
            Distribution::Uniform { r_max_mm: f64::NAN }
                .validate()
                .is_err()
        );
        let e = Distribution::Normal {
            scale_mm: 1.0,
            rho: 1.0,
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("rho"));
    }
}
