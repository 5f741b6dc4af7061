//! The focal plane as SVG: patrol annuli, bases, both arms, fiducials.
//!
//! SVG's y axis points down; the focal plane's points up, so every point goes
//! through [`to_svg`]. Lengths are in mm: one SVG unit is one millimetre.

use csa_core::{Configuration, FocalPlane, Pose};
use glam::DVec2;
use leptos::prelude::*;

/// Margin around the outermost patrol annulus (mm).
const MARGIN_MM: f64 = 4.0;

fn to_svg(p: DVec2) -> (f64, f64) {
    (p.x, -p.y)
}

/// An annulus as one path, the hole cut out by the even-odd rule.
fn annulus_path(centre: DVec2, inner: f64, outer: f64) -> String {
    let (x, y) = to_svg(centre);
    let circle = |r: f64| {
        format!(
            "M {} {y} a {r} {r} 0 1 0 {} 0 a {r} {r} 0 1 0 {} 0 Z",
            x - r,
            2.0 * r,
            -2.0 * r
        )
    };
    format!("{} {}", circle(outer), circle(inner))
}

/// The view box that holds every robot's patrol annulus and every fiducial.
fn view_box(plane: &FocalPlane) -> String {
    let reach = plane.geometry.max_reach_mm() + plane.geometry.collision_buffer_mm + MARGIN_MM;
    let points = plane
        .robots
        .iter()
        .map(|r| r.base)
        .chain(plane.fiducials.iter().map(|f| f.circle.centre));
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    if !lo.is_finite() {
        return "-10 -10 20 20".into();
    }
    let (lo, hi) = (lo - reach, hi + reach);
    format!("{} {} {} {}", lo.x, -hi.y, hi.x - lo.x, hi.y - lo.y)
}

/// The whole plane at one configuration.
#[component]
pub fn PlaneView(plane: FocalPlane, config: Configuration) -> impl IntoView {
    let geometry = plane.geometry.clone();
    let robots = plane
        .robots
        .iter()
        .enumerate()
        .map(|(i, robot)| {
            let pose = plane.pose(i, config.angles[i]);
            view! {
                <RobotGlyph
                    id=robot.id
                    base=robot.base
                    enabled=robot.enabled
                    pose=pose
                    inner=geometry.min_reach_mm()
                    outer=geometry.max_reach_mm()
                    buffer=geometry.collision_buffer_mm
                />
            }
        })
        .collect_view();
    let fiducials = plane
        .fiducials
        .iter()
        .map(|f| {
            let (cx, cy) = to_svg(f.circle.centre);
            view! { <circle class="fiducial" data-id=f.id cx=cx cy=cy r=f.circle.radius_mm /> }
        })
        .collect_view();
    view! {
        <svg class="plane" data-testid="plane" viewBox=view_box(&plane) xmlns="http://www.w3.org/2000/svg">
            {robots}
            {fiducials}
        </svg>
    }
}

/// One astrobot: its patrol annulus, base, first arm, second arm drawn as its
/// collision capsule (a line as wide as twice the buffer, round caps), fibre.
#[component]
fn RobotGlyph(
    id: u32,
    base: DVec2,
    enabled: bool,
    pose: Pose,
    inner: f64,
    outer: f64,
    buffer: f64,
) -> impl IntoView {
    let (bx, by) = to_svg(base);
    let (ex, ey) = to_svg(pose.elbow);
    let (fx, fy) = to_svg(pose.fibre);
    let (sx, sy) = to_svg(pose.segment.a);
    let (tx, ty) = to_svg(pose.segment.b);
    let class = if enabled { "robot" } else { "robot disabled" };
    view! {
        <g class=class data-id=id>
            <path class="annulus" d=annulus_path(base, inner, outer) />
            <line class="beta-arm" x1=sx y1=sy x2=tx y2=ty stroke-width=2.0 * buffer />
            <line class="alpha-arm" x1=bx y1=by x2=ex y2=ey stroke-width=1.2 />
            <circle class="base" cx=bx cy=by r=1.0 />
            <circle class="fibre" cx=fx cy=fy r=0.5 />
            <text class="label" x=bx y=by + 5.0>{id}</text>
        </g>
    }
}
