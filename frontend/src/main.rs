//! The csa console: a Leptos app that runs the core in the browser.
//!
//! At this stage it draws the paper's 19-robot bench from `csa-core`, every
//! robot folded; planning, playback and operations come in later issues.

mod plane;

use csa_core::{Configuration, FocalPlane};
use leptos::prelude::*;

fn main() {
    console_error_panic_hook::set_once();
    leptos::mount::mount_to_body(App);
}

/// The page: a header with what is shown, and the focal plane.
#[component]
fn App() -> impl IntoView {
    let plane = FocalPlane::bench19();
    let config = Configuration::folded(plane.len());
    let summary = format!(
        "{} robots · {} geometry · pitch {} mm · folded",
        plane.len(),
        plane.geometry.name,
        plane.geometry.pitch_mm
    );
    view! {
        <header class="top">
            <h1>"csa · astrobot planner"</h1>
            <span class="summary" data-testid="summary">{summary}</span>
        </header>
        <main>
            <plane::PlaneView plane=plane config=config />
        </main>
        <footer>"Completeness seeker algorithm · Macktoobian et al. 2020"</footer>
    }
}
