//! Small SVG plots: lines over time and histograms, drawn by hand (a few
//! dozen elements; a plotting crate would add weight to the page's Wasm for
//! no gain).

use leptos::prelude::*;

use super::State;

const W: f64 = 320.0;
const H: f64 = 140.0;
const PAD: f64 = 30.0;

/// A series: name, CSS class, points.
pub type Series = (String, &'static str, Vec<(f64, f64)>);

/// Lines of `series` in one box, with axis labels and a time marker.
#[component]
pub fn LinePlot(
    title: String,
    x_label: &'static str,
    y_label: &'static str,
    series: Vec<Series>,
    #[prop(optional)] marker: Option<Signal<f64>>,
    #[prop(optional)] testid: &'static str,
) -> impl IntoView {
    let pts = series.iter().flat_map(|s| s.2.iter().copied());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, f64::NEG_INFINITY);
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x1.is_nan() || x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1.is_nan() || y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let sx = move |x: f64| PAD + (x - x0) / (x1 - x0) * (W - PAD - 8.0);
    let sy = move |y: f64| H - PAD + 10.0 - (y - y0) / (y1 - y0) * (H - PAD - 4.0);
    let lines = series
        .iter()
        .map(|(name, class, p)| {
            let d: String = p.iter().map(|&(x, y)| format!("{:.1},{:.1} ", sx(x), sy(y))).collect();
            view! { <polyline class=format!("series {class}") points=d><title>{name.clone()}</title></polyline> }
        })
        .collect_view();
    let legend = legend(
        series
            .iter()
            .map(|(name, class, _)| (name.clone(), *class))
            .collect(),
    );
    let mark = move || {
        marker.map(|m| {
            let x = sx(m.get().clamp(x0, x1));
            view! { <line class="marker" x1=x x2=x y1=4.0 y2=H - PAD + 10.0 /> }
        })
    };
    view! {
        <figure class="plot" data-testid=testid>
            <figcaption>{title}</figcaption>
            <svg viewBox=format!("0 0 {W} {H}") xmlns="http://www.w3.org/2000/svg">
                <line class="axis" x1=PAD y1=H - PAD + 10.0 x2=W - 8.0 y2=H - PAD + 10.0 />
                <line class="axis" x1=PAD y1=4.0 x2=PAD y2=H - PAD + 10.0 />
                <text class="tick" x=PAD y=H - 6.0>{format!("{x0:.3}").trim_end_matches('0').trim_end_matches('.').to_string()}</text>
                <text class="tick end" x=W - 8.0 y=H - 6.0>{format!("{x1:.1} {x_label}")}</text>
                <text class="tick end" x=PAD - 3.0 y=sy(y1) + 4.0>{format!("{y1:.2}")}</text>
                <text class="tick end" x=PAD - 3.0 y=sy(y0)>{format!("{y0:.2}")}</text>
                <text class="tick" x=PAD + 4.0 y=12.0>{y_label}</text>
                {lines}
                {legend}
                {mark}
            </svg>
        </figure>
    }
}

/// Bars of counts per bin for several series side by side.
#[component]
pub fn Histogram(
    title: String,
    x_label: &'static str,
    bins: Vec<String>,
    series: Vec<(String, &'static str, Vec<u32>)>,
    #[prop(optional)] testid: &'static str,
) -> impl IntoView {
    let max = series
        .iter()
        .flat_map(|s| s.2.iter().copied())
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    let n = bins.len().max(1) as f64;
    let slot = (W - PAD - 8.0) / n;
    let bar = slot * 0.8 / series.len().max(1) as f64;
    let bars = series
        .iter()
        .enumerate()
        .flat_map(|(k, (name, class, counts))| {
            counts.iter().enumerate().map(move |(b, &c)| {
                let h = c as f64 / max * (H - PAD - 4.0);
                let x = PAD + b as f64 * slot + slot * 0.1 + k as f64 * bar;
                view! { <rect class=format!("bar {class}") x=x y=H - PAD + 10.0 - h width=bar height=h><title>{format!("{name}: {c}")}</title></rect> }
            })
        })
        .collect_view();
    let labels = bins
        .iter()
        .enumerate()
        .map(|(b, l)| view! { <text class="tick mid" x=PAD + (b as f64 + 0.5) * slot y=H - 6.0>{l.clone()}</text> })
        .collect_view();
    let legend = legend(
        series
            .iter()
            .map(|(name, class, _)| (name.clone(), *class))
            .collect(),
    );
    view! {
        <figure class="plot" data-testid=testid>
            <figcaption>{title}</figcaption>
            <svg viewBox=format!("0 0 {W} {H}") xmlns="http://www.w3.org/2000/svg">
                <line class="axis" x1=PAD y1=H - PAD + 10.0 x2=W - 8.0 y2=H - PAD + 10.0 />
                <text class="tick end" x=PAD - 3.0 y=14.0>{format!("{max:.0}")}</text>
                <text class="tick end" x=W - 8.0 y=H - 18.0>{x_label}</text>
                {bars}
                {labels}
                {legend}
            </svg>
        </figure>
    }
}

/// The plan's fraction of robots on target and minimum clearance over time.
#[component]
pub fn MotionPlots() -> impl IntoView {
    let state = expect_context::<State>();
    let marker = Signal::derive(move || state.t.get());
    move || {
        state.planned.get().map(|p| {
            let c = &p.curves;
            let on: Vec<(f64, f64)> = c.t_s.iter().zip(&c.on_target).map(|(&t, &f)| (t, f)).collect();
            let cl: Vec<(f64, f64)> = c
                .t_s
                .iter()
                .zip(&c.clearance_mm)
                .filter_map(|(&t, c)| c.map(|c| (t, c)))
                .collect();
            view! {
                <div class="plots">
                    <LinePlot title="Robots on target".into() x_label="s" y_label="fraction" series=vec![("on target".into(), "a", on)] marker=marker testid="plot-on-target" />
                    <LinePlot title="Minimum clearance".into() x_label="s" y_label="mm" series=vec![("clearance".into(), "b", cl)] marker=marker testid="plot-clearance" />
                </div>
            }
        })
    }
}

/// One line of legend per series (name, CSS class), top right.
fn legend(series: Vec<(String, &'static str)>) -> impl IntoView {
    series
        .into_iter()
        .enumerate()
        .map(|(k, (name, class))| view! { <text class=format!("legend {class}") x=W - 8.0 y=14.0 + 12.0 * k as f64>{name}</text> })
        .collect_view()
}
