//! The sky onto the focal plane: the gnomonic (tangent-plane) projection about
//! a field centre, times the telescope's plate scale.
//!
//! For a field centre (ra0, dec0) and a point (ra, dec), with
//! `cos c = sin dec0 sin dec + cos dec0 cos dec cos(ra - ra0)`:
//!
//! ```text
//! xi  = cos dec sin(ra - ra0) / cos c
//! eta = (cos dec0 sin dec - sin dec0 cos dec cos(ra - ra0)) / cos c
//! ```
//!
//! `xi` and `eta` are tangents of angles; the focal-plane position is
//! `plate_scale * (180 / pi) * (xi, eta)` mm, so a point one degree north of
//! the centre lands at `plate_scale * tan(1 deg) * 180 / pi`. Before rotation
//! +x points to increasing RA (east) and +y to the north; the field rotation
//! then turns the plane counter-clockwise.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Focal-plane millimetres per degree on the sky at the field centre.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlateScale {
    /// Millimetres per degree.
    pub mm_per_deg: f64,
}

impl PlateScale {
    /// The 2.5 m Sloan telescope at APO: 217.7358 mm/deg.
    pub const APO: Self = Self {
        mm_per_deg: 217.7358,
    };
    /// The du Pont telescope at LCO: 330.275 mm/deg.
    pub const LCO: Self = Self {
        mm_per_deg: 330.275,
    };

    /// A preset by name (`apo`, `lco`) or a number of mm per degree.
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "apo" => Some(Self::APO),
            "lco" => Some(Self::LCO),
            other => other
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .map(|mm_per_deg| Self { mm_per_deg }),
        }
    }
}

/// Where the telescope points and how its field maps onto the focal plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Field {
    /// Right ascension of the field centre (degrees).
    pub centre_ra_deg: f64,
    /// Declination of the field centre (degrees).
    pub centre_dec_deg: f64,
    /// The plate scale.
    pub plate_scale: PlateScale,
    /// Counter-clockwise rotation of the projected field (degrees).
    pub rotation_deg: f64,
    /// Field radius on the sky (degrees): farther objects are outside.
    pub radius_deg: f64,
}

impl Field {
    /// An APO field (1.5 degree radius) centred on (ra, dec) degrees.
    pub fn apo(centre_ra_deg: f64, centre_dec_deg: f64) -> Self {
        Self {
            centre_ra_deg,
            centre_dec_deg,
            plate_scale: PlateScale::APO,
            rotation_deg: 0.0,
            radius_deg: 1.5,
        }
    }

    /// An LCO field (1.1 degree radius) centred on (ra, dec) degrees.
    pub fn lco(centre_ra_deg: f64, centre_dec_deg: f64) -> Self {
        Self {
            plate_scale: PlateScale::LCO,
            radius_deg: 1.1,
            ..Self::apo(centre_ra_deg, centre_dec_deg)
        }
    }

    /// The angular distance (degrees) from the field centre to (ra, dec).
    pub fn separation_deg(&self, ra_deg: f64, dec_deg: f64) -> f64 {
        let (d0, d) = (self.centre_dec_deg.to_radians(), dec_deg.to_radians());
        let dra = (ra_deg - self.centre_ra_deg).to_radians();
        // Haversine: accurate for the small separations of a field.
        let h = ((d - d0) / 2.0).sin().powi(2) + d0.cos() * d.cos() * (dra / 2.0).sin().powi(2);
        (2.0 * h.sqrt().min(1.0).asin()).to_degrees()
    }

    /// The focal-plane position (mm) of (ra, dec) degrees, or `None` when the
    /// point is 90 degrees or more from the centre (it has no projection).
    pub fn project(&self, ra_deg: f64, dec_deg: f64) -> Option<DVec2> {
        let (d0, d) = (self.centre_dec_deg.to_radians(), dec_deg.to_radians());
        let dra = (ra_deg - self.centre_ra_deg).to_radians();
        let cos_c = d0.sin() * d.sin() + d0.cos() * d.cos() * dra.cos();
        if cos_c <= 0.0 {
            return None;
        }
        let xi = d.cos() * dra.sin() / cos_c;
        let eta = (d0.cos() * d.sin() - d0.sin() * d.cos() * dra.cos()) / cos_c;
        let scale = self.plate_scale.mm_per_deg * 180.0 / std::f64::consts::PI;
        Some(DVec2::from_angle(self.rotation_deg.to_radians()).rotate(scale * DVec2::new(xi, eta)))
    }

    /// The sky position (ra in [0, 360), dec) in degrees of a focal-plane
    /// point (mm): the inverse of [`Field::project`].
    pub fn deproject(&self, p: DVec2) -> (f64, f64) {
        let scale = self.plate_scale.mm_per_deg * 180.0 / std::f64::consts::PI;
        let t = DVec2::from_angle(-self.rotation_deg.to_radians()).rotate(p) / scale;
        let (xi, eta) = (t.x, t.y);
        let d0 = self.centre_dec_deg.to_radians();
        let rho = (xi * xi + eta * eta).sqrt();
        if rho == 0.0 {
            return (self.centre_ra_deg.rem_euclid(360.0), self.centre_dec_deg);
        }
        let c = rho.atan();
        let (sin_c, cos_c) = c.sin_cos();
        let dec = (cos_c * d0.sin() + eta * sin_c * d0.cos() / rho).asin();
        let ra = self.centre_ra_deg.to_radians()
            + (xi * sin_c).atan2(rho * d0.cos() * cos_c - eta * d0.sin() * sin_c);
        (ra.to_degrees().rem_euclid(360.0), dec.to_degrees())
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    #[test]
    fn centre_maps_to_origin() {
        let f = Field::apo(150.0, 2.2);
        let p = f.project(150.0, 2.2).unwrap();
        assert!(p.length() < 1e-12, "{p}");
    }

    #[test]
    fn one_degree_north_on_the_meridian() {
        for f in [Field::apo(10.0, 30.0), Field::lco(200.0, -60.0)] {
            let p = f.project(f.centre_ra_deg, f.centre_dec_deg + 1.0).unwrap();
            let expected =
                f.plate_scale.mm_per_deg * 1f64.to_radians().tan() * 180.0 / std::f64::consts::PI;
            assert!(p.x.abs() < 1e-9, "{p}");
            assert!((p.y - expected).abs() < 1e-9, "{} vs {expected}", p.y);
        }
    }

    #[test]
    fn east_is_plus_x_and_rotation_turns_counter_clockwise() {
        let mut f = Field::apo(0.0, 0.0);
        let east = f.project(0.5, 0.0).unwrap();
        assert!(east.x > 0.0 && east.y.abs() < 1e-9);
        f.rotation_deg = 90.0;
        let turned = f.project(0.5, 0.0).unwrap();
        assert!(
            (turned - DVec2::new(0.0, east.x)).length() < 1e-9,
            "{turned}"
        );
    }

    #[test]
    fn plane_to_sky_to_plane_round_trip() {
        let mut f = Field::lco(359.5, -45.0);
        f.rotation_deg = 33.0;
        for i in 0..200 {
            let a = i as f64 * 0.1;
            let p = DVec2::new(a.cos(), a.sin()) * (i as f64 * 1.7);
            let (ra, dec) = f.deproject(p);
            assert!((0.0..360.0).contains(&ra));
            let back = f.project(ra, dec).unwrap();
            assert!((back - p).length() < 1e-8, "{p} -> ({ra}, {dec}) -> {back}");
        }
    }

    #[test]
    fn separation_and_far_points() {
        let f = Field::apo(100.0, 0.0);
        assert!((f.separation_deg(101.0, 0.0) - 1.0).abs() < 1e-9);
        assert!(f.project(280.0, 0.0).is_none());
        assert_eq!(PlateScale::parse("LCO"), Some(PlateScale::LCO));
        assert_eq!(PlateScale::parse("200").unwrap().mm_per_deg, 200.0);
        assert_eq!(PlateScale::parse("-3"), None);
    }
}
