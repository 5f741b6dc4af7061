//! The completeness condition (the paper's eq. 4), per neighbourhood:
//! `q_T = -(Lambda + Gamma)^-1 Theta`.
//!
//! Reconstruction (`../shared/reference/algorithm.md`): stack a
//! neighbourhood's fibre positions p and targets t. For the ferrule form of
//! the field, the gradient of the neighbourhood's total field is exactly
//! `g = (Lambda + Gamma(p)) p + Theta` with
//!
//! - `Lambda = 2 diag(l1 + l3 |N_i|) (x) I2` (attraction and cooperation),
//! - `Gamma(p) = 4 l2 L(w(p)) (x) I2`, L the graph Laplacian of the pairwise
//!   weights `w_ij = f f'`, `f = (r^2 - D^2) / (r^2 - d^2)` and
//!   `f' = (D^2 - d^2) / (r^2 - d^2)^2` for adjacent members closer than D
//!   (zero otherwise): the gradient of `l2 min(0, f)^2` in q_i is
//!   `4 l2 w_ij (q_i - q_j)`,
//! - `Theta = -Lambda t`.
//!
//! Freezing Gamma at the targets, the condition holds when solving
//! `(Lambda + Gamma(t)) q = -Theta` gives back the targets (the residual
//! `|q - t|` vanishes: every pair of adjacent targets at least D apart, or
//! more generally `Gamma(t) t = 0`) and the linearised system is stable (the
//! smallest eigenvalue of `Lambda + Gamma(t)` is positive). Then the target
//! configuration is a stable equilibrium of the neighbourhood; it does not by
//! itself rule out getting stuck on the way. Both blocks act on x and y
//! alike, so each solve is one n x n system per axis (n <= 7).

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::CapfParams;
use crate::focal_plane::FocalPlane;

/// The paper's modification steps dl (section 3.1), tried in this order.
pub const MODIFICATION_STEPS: [f64; 5] = [0.001, 0.005, 0.01, 0.05, 0.1];

/// One robot's attraction weights: lambda_1 and lambda_3.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Attractive weight lambda_1.
    pub l1: f64,
    /// Cooperative attractive weight lambda_3.
    pub l3: f64,
}

/// The verdict on one neighbourhood and the quantities behind it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NeighbourhoodVerdict {
    /// The neighbourhood's central robot (positioner id).
    pub centre: u32,
    /// Its members, the centre first (positioner ids).
    pub members: Vec<u32>,
    /// Whether the condition holds.
    pub complete: bool,
    /// The diagonal of Lambda, per member (each entry acts on x and y).
    pub lambda: Vec<f64>,
    /// Gamma(t) per pair of members (each entry acts on x and y).
    pub gamma: Vec<Vec<f64>>,
    /// Theta = -Lambda t, per member (mm).
    pub theta: Vec<[f64; 2]>,
    /// The largest distance between a target and the equilibrium the
    /// linearised field predicts for it (mm); infinite when two adjacent
    /// targets are within the safety radius d.
    pub residual_mm: f64,
    /// The smallest eigenvalue of Lambda + Gamma(t).
    pub min_eigenvalue: f64,
}

/// The condition for every neighbourhood of `plane`, with each robot's
/// target fibre position (mm, plane order).
pub fn check(
    plane: &FocalPlane,
    targets: &[DVec2],
    params: &CapfParams,
) -> Vec<NeighbourhoodVerdict> {
    let weights = vec![Weights::of(params); plane.len()];
    (0..plane.len())
        .map(|i| check_neighbourhood(plane, targets, i, params, &weights))
        .collect()
}

impl Weights {
    /// The parameters' own weights.
    pub fn of(params: &CapfParams) -> Self {
        Self {
            l1: params.l1,
            l3: params.l3,
        }
    }
}

/// What the completeness seeking found: the condition per neighbourhood
/// after the modification rounds, and the weights to coordinate with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Seeking {
    /// Per neighbourhood (plane order of its centre), the last verdict.
    pub verdicts: Vec<NeighbourhoodVerdict>,
    /// Per neighbourhood, the modification rounds tried (0: complete as
    /// given; 5 with `verdicts` still incomplete: none helped).
    pub rounds: Vec<usize>,
    /// Per robot, the weights to coordinate with.
    pub weights: Vec<Weights>,
}

impl Seeking {
    /// The most rounds any neighbourhood needed.
    pub fn max_rounds(&self) -> usize {
        self.rounds.iter().copied().max().unwrap_or(0)
    }

    /// Whether every neighbourhood satisfies the condition.
    pub fn complete(&self) -> bool {
        self.verdicts.iter().all(|v| v.complete)
    }
}

/// The CSA's check and modification rounds (section 3.1): each
/// neighbourhood that fails the condition tries `l1 - dl`, `l3 + dl` for
/// its members, dl from [`MODIFICATION_STEPS`] in order, until the condition
/// holds; one round per step tried. The modification is per neighbourhood
/// (a robot in several modified neighbourhoods keeps the largest dl), and
/// `l1` stays positive.
pub fn seek(plane: &FocalPlane, targets: &[DVec2], params: &CapfParams) -> Seeking {
    let base = Weights::of(params);
    let mut weights = vec![base; plane.len()];
    let mut verdicts = Vec::with_capacity(plane.len());
    let mut rounds = vec![0; plane.len()];
    for (centre, rounds) in rounds.iter_mut().enumerate() {
        let mut verdict = check_neighbourhood(plane, targets, centre, params, &weights);
        if !verdict.complete {
            let members = plane.neighbourhood(centre);
            for (round, dl) in MODIFICATION_STEPS.iter().enumerate() {
                if base.l1 - dl <= 0.0 {
                    break;
                }
                let mut trial = weights.clone();
                for &m in &members {
                    let w = &mut trial[m];
                    // The larger modification wins for shared members.
                    w.l1 = w.l1.min(base.l1 - dl);
                    w.l3 = w.l3.max(base.l3 + dl);
                }
                *rounds = round + 1;
                verdict = check_neighbourhood(plane, targets, centre, params, &trial);
                if verdict.complete || round + 1 == MODIFICATION_STEPS.len() {
                    weights = trial;
                    break;
                }
            }
        }
        verdicts.push(verdict);
    }
    Seeking {
        verdicts,
        rounds,
        weights,
    }
}

/// The condition for the neighbourhood of robot `centre` (plane index).
pub fn check_neighbourhood(
    plane: &FocalPlane,
    targets: &[DVec2],
    centre: usize,
    params: &CapfParams,
    weights: &[Weights],
) -> NeighbourhoodVerdict {
    let members = plane.neighbourhood(centre);
    let n = members.len();
    let (big_d2, d2) = (params.envelope_mm.powi(2), params.safety_mm.powi(2));
    let lambda: Vec<f64> = members
        .iter()
        .map(|&i| 2.0 * (weights[i].l1 + weights[i].l3 * plane.adjacent(i).len() as f64))
        .collect();
    let mut gamma = vec![vec![0.0; n]; n];
    let mut touching = false;
    for a in 0..n {
        for b in a + 1..n {
            let (i, j) = (members[a], members[b]);
            if !plane.adjacent(i).contains(&j) {
                continue;
            }
            let r2 = targets[i].distance_squared(targets[j]);
            if r2 >= big_d2 {
                continue;
            }
            if r2 <= d2 {
                touching = true;
                continue;
            }
            let f = (r2 - big_d2) / (r2 - d2);
            let df = (big_d2 - d2) / (r2 - d2).powi(2);
            let w = 4.0 * params.l2 * f * df;
            // Laplacian: +w on the diagonal, -w off it.
            gamma[a][a] += w;
            gamma[b][b] += w;
            gamma[a][b] -= w;
            gamma[b][a] -= w;
        }
    }
    let theta: Vec<[f64; 2]> = members
        .iter()
        .zip(&lambda)
        .map(|(&i, &l)| [-l * targets[i].x, -l * targets[i].y])
        .collect();
    let matrix: Vec<Vec<f64>> = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| gamma[a][b] + if a == b { lambda[a] } else { 0.0 })
                .collect()
        })
        .collect();
    let residual_mm = if touching {
        f64::INFINITY
    } else {
        let solve_axis =
            |axis: usize| solve(&matrix, &theta.iter().map(|t| -t[axis]).collect::<Vec<_>>());
        match (solve_axis(0), solve_axis(1)) {
            (Some(x), Some(y)) => (0..n)
                .map(|a| DVec2::new(x[a], y[a]).distance(targets[members[a]]))
                .fold(0.0, f64::max),
            _ => f64::INFINITY,
        }
    };
    let min_eigenvalue = symmetric_eigenvalues(matrix)
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    NeighbourhoodVerdict {
        centre: plane.robots[centre].id,
        members: members.iter().map(|&i| plane.robots[i].id).collect(),
        complete: residual_mm <= params.completeness_tolerance_mm && min_eigenvalue > 0.0,
        lambda,
        gamma,
        theta,
        residual_mm,
        min_eigenvalue,
    }
}

/// Solves `m x = rhs` by Gaussian elimination with partial pivoting; `None`
/// when `m` is singular. Written here: the systems are at most 7 x 7, and a
/// linear-algebra crate would be a large dependency for the Wasm build.
// Index loops read like the textbook algorithm; iterators would not.
#[allow(clippy::needless_range_loop)]
fn solve(m: &[Vec<f64>], rhs: &[f64]) -> Option<Vec<f64>> {
    let n = rhs.len();
    let mut a: Vec<Vec<f64>> = m
        .iter()
        .zip(rhs)
        .map(|(row, &r)| row.iter().copied().chain([r]).collect())
        .collect();
    for col in 0..n {
        let pivot = (col..n).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[pivot][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, pivot);
        for row in col + 1..n {
            let factor = a[row][col] / a[col][col];
            for k in col..=n {
                a[row][k] -= factor * a[col][k];
            }
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (a[row][n] - s) / a[row][row];
    }
    Some(x)
}

/// The eigenvalues of a symmetric matrix by cyclic Jacobi rotations (exact
/// to rounding for the small matrices here).
#[allow(clippy::needless_range_loop)]
fn symmetric_eigenvalues(mut a: Vec<Vec<f64>>) -> Vec<f64> {
    let n = a.len();
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|p| (0..n).filter(move |&q| q != p).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        if off < 1e-24 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let sign = if theta >= 0.0 { 1.0 } else { -1.0 };
                let t = sign / (theta.abs() + (theta * theta + 1.0).sqrt());
                let (c, s) = (1.0 / (t * t + 1.0).sqrt(), t / (t * t + 1.0).sqrt());
                for k in 0..n {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    (0..n).map(|i| a[i][i]).collect()
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use crate::focal_plane::Configuration;

    fn folded_fibres(plane: &FocalPlane) -> Vec<DVec2> {
        let c = Configuration::folded(plane.len());
        (0..plane.len())
            .map(|i| plane.pose(i, c.angles[i]).fibre)
            .collect()
    }

    #[test]
    fn targets_apart_satisfy_the_condition() {
        let plane = FocalPlane::bench19();
        let params = CapfParams::default();
        let verdicts = check(&plane, &folded_fibres(&plane), &params);
        assert_eq!(verdicts.len(), 19);
        let centre = &verdicts[0];
        assert!(centre.complete, "{centre:?}");
        assert_eq!(centre.members.len(), 7);
        assert!(centre.residual_mm < 1e-9);
        // Lambda = 2 (l1 + l3 |N|) with six adjacent robots: 2 (1 + 0.6).
        assert!((centre.lambda[0] - 3.2).abs() < 1e-12);
        assert!(
            (centre.min_eigenvalue - centre.lambda.iter().copied().fold(f64::INFINITY, f64::min))
                .abs()
                < 1e-9
        );
        assert!(centre.gamma.iter().flatten().all(|&g| g == 0.0));
    }

    #[test]
    fn close_targets_break_it() {
        let plane = FocalPlane::bench19();
        let params = CapfParams::default();
        let mut t = folded_fibres(&plane);
        // Robot 2's target 5 mm from robot 1's: inside D = 7, outside d = 4.
        t[1] = t[0] + DVec2::new(5.0, 0.0);
        let w = vec![Weights::of(&params); plane.len()];
        let v = check_neighbourhood(&plane, &t, 0, &params, &w);
        assert!(!v.complete);
        assert!(v.residual_mm > 1e-3, "{}", v.residual_mm);
        assert!(v.gamma[0][1] > 0.0 && v.gamma[0][0] < 0.0);
        // Within d the barrier is infinite.
        t[1] = t[0] + DVec2::new(3.0, 0.0);
        assert!(
            check_neighbourhood(&plane, &t, 0, &params, &w)
                .residual_mm
                .is_infinite()
        );
    }

    #[test]
    fn modification_rounds_repair_a_slight_incompleteness() {
        let plane = FocalPlane::bench19();
        let params = CapfParams::default();
        let folded = folded_fibres(&plane);
        // Pairs of adjacent targets a little inside D: the rounds raise
        // Lambda, which pulls the equilibrium back towards the targets.
        let mut repaired = 0;
        for k in 0..60 {
            let mut t = folded.clone();
            t[1] = t[0] + DVec2::new(6.4 + 0.01 * f64::from(k), 0.0);
            let plain = check(&plane, &t, &params);
            let sought = seek(&plane, &t, &params);
            if plain[0].complete {
                assert_eq!(sought.rounds[0], 0);
                continue;
            }
            assert!(sought.rounds[0] >= 1);
            assert!(sought.verdicts[0].residual_mm < plain[0].residual_mm);
            if sought.verdicts[0].complete {
                repaired += 1;
                let w = sought.weights[0];
                let dl = MODIFICATION_STEPS[sought.rounds[0] - 1];
                assert!((w.l1 - (params.l1 - dl)).abs() < 1e-12);
                assert!((w.l3 - (params.l3 + dl)).abs() < 1e-12);
            } else {
                assert_eq!(sought.rounds[0], MODIFICATION_STEPS.len());
            }
        }
        assert!(repaired > 0, "no case was repaired by the rounds");
    }

    #[test]
    fn linear_algebra_helpers() {
        let m = vec![vec![4.0, 1.0], vec![1.0, 3.0]];
        let x = solve(&m, &[1.0, 2.0]).unwrap();
        assert!((4.0 * x[0] + x[1] - 1.0).abs() < 1e-12 && (x[0] + 3.0 * x[1] - 2.0).abs() < 1e-12);
        assert!(solve(&[vec![1.0, 2.0], vec![2.0, 4.0]], &[1.0, 1.0]).is_none());
        let mut e = symmetric_eigenvalues(m);
        e.sort_by(f64::total_cmp);
        let expected = [(7.0 - 5f64.sqrt()) / 2.0, (7.0 + 5f64.sqrt()) / 2.0];
        assert!(
            (e[0] - expected[0]).abs() < 1e-12 && (e[1] - expected[1]).abs() < 1e-12,
            "{e:?}"
        );
    }
}
