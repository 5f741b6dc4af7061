//! A uniform grid over points of the plane: finds every point within one cell
//! of a query in time proportional to the points near it.
//!
//! Written here rather than taken from a spatial-index crate: focal planes
//! are dense and regular, so a flat array of cells over the bounding box
//! (compressed rows, no hashing) is both the simplest and the fastest index,
//! and it has no dependency to build for Wasm.

use glam::DVec2;

/// Points bucketed into square cells.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    /// Cell side (mm): the largest query radius it answers.
    pub cell_mm: f64,
    /// Cell coordinates of the bounding box's lower-left cell.
    origin: (i64, i64),
    /// Cells per row, rows.
    width: i64,
    height: i64,
    /// `items[start[c]..start[c + 1]]` are the points of cell `c` (row-major).
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    /// A grid of cells `cell_mm` wide (mm) over `points`.
    pub fn new(points: &[DVec2], cell_mm: f64) -> Self {
        let cell = |p: DVec2| {
            (
                (p.x / cell_mm).floor() as i64,
                (p.y / cell_mm).floor() as i64,
            )
        };
        let cells: Vec<(i64, i64)> = points.iter().map(|&p| cell(p)).collect();
        let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
        for &(x, y) in &cells {
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        }
        if cells.is_empty() {
            (lo, hi) = ((0, 0), (0, 0));
        }
        let (width, height) = (hi.0 - lo.0 + 1, hi.1 - lo.1 + 1);
        let index = |(x, y): (i64, i64)| ((y - lo.1) * width + (x - lo.0)) as usize;
        let mut start = vec![0u32; (width * height) as usize + 1];
        for &c in &cells {
            start[index(c) + 1] += 1;
        }
        for k in 1..start.len() {
            start[k] += start[k - 1];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; points.len()];
        for (i, &c) in cells.iter().enumerate() {
            let k = index(c);
            items[fill[k] as usize] = i as u32;
            fill[k] += 1;
        }
        Self {
            cell_mm,
            origin: lo,
            width,
            height,
            start,
            items,
        }
    }

    /// Indices of the points in the 3 x 3 cells around `p`: a superset of
    /// those within one cell side of it.
    pub fn near(&self, p: DVec2) -> impl Iterator<Item = usize> + '_ {
        let cx = (p.x / self.cell_mm).floor() as i64 - self.origin.0;
        let cy = (p.y / self.cell_mm).floor() as i64 - self.origin.1;
        let (x0, x1) = ((cx - 1).max(0), (cx + 1).min(self.width - 1));
        (cy - 1..=cy + 1)
            .filter(move |&y| y >= 0 && y < self.height && x0 <= x1)
            .flat_map(move |y| {
                // The three cells of a row are contiguous in `items`.
                let a = self.start[(y * self.width + x0) as usize] as usize;
                let b = self.start[(y * self.width + x1) as usize + 1] as usize;
                self.items[a..b].iter().map(|&i| i as usize)
            })
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    #[test]
    fn near_is_a_superset_of_the_points_within_one_cell() {
        let points: Vec<DVec2> = (0..400)
            .map(|k| {
                DVec2::new(
                    (k * 37 % 101) as f64 - 50.0,
                    (k * 53 % 97) as f64 * 1.3 - 60.0,
                )
            })
            .collect();
        let grid = Grid::new(&points, 10.0);
        for q in [
            DVec2::new(0.0, 0.0),
            DVec2::new(-49.0, 60.0),
            DVec2::new(500.0, 0.0),
            DVec2::new(12.5, -33.3),
        ] {
            let near: Vec<usize> = grid.near(q).collect();
            for (i, p) in points.iter().enumerate() {
                if p.distance(q) <= 10.0 {
                    assert!(near.contains(&i), "{q} misses {i}");
                }
            }
            let mut sorted = near.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), near.len(), "no point twice");
        }
        assert_eq!(Grid::new(&[], 5.0).near(DVec2::ZERO).count(), 0);
    }
}
