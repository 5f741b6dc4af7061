//! The explore view for students: N scenarios in the worker (direct and
//! two-phase), histograms of modification rounds and convergence times as
//! in the paper's figures, and one parameter swept against the
//! completeness rate.

use csa_frontend::messages::{Case, Request, Sweep};
use leptos::prelude::*;

use super::State;
use super::plots::{Histogram, LinePlot};

fn counts(values: impl Iterator<Item = usize>, bins: usize) -> Vec<u32> {
    let mut c = vec![0; bins];
    for v in values {
        c[v.min(bins - 1)] += 1;
    }
    c
}

fn class(coordination: &str) -> &'static str {
    if coordination == "direct" { "a" } else { "b" }
}

#[component]
fn Figures(cases: Vec<Case>) -> impl IntoView {
    let plain: Vec<&Case> = cases
        .iter()
        .filter(|c| c.value.is_none() || c.value == cases[0].value)
        .collect();
    let rounds = plain
        .iter()
        .map(|c| {
            (
                c.coordination.clone(),
                class(&c.coordination),
                counts(c.rounds.iter().copied(), 6),
            )
        })
        .collect();
    let t_max = plain
        .iter()
        .flat_map(|c| c.times_s.iter().copied())
        .fold(0.0, f64::max);
    let width = ((t_max / 8.0).ceil()).max(1.0);
    let time_bins: Vec<String> = (0..8).map(|b| format!("{:.0}", b as f64 * width)).collect();
    let times = plain
        .iter()
        .map(|c| {
            (
                c.coordination.clone(),
                class(&c.coordination),
                counts(c.times_s.iter().map(|t| (t / width) as usize), 8),
            )
        })
        .collect();
    let swept = cases.iter().any(|c| c.value.is_some()) && cases.len() > 2;
    let rate = |coordination: &str| -> Vec<(f64, f64)> {
        cases
            .iter()
            .filter(|c| c.coordination == coordination)
            .filter_map(|c| Some((c.value?, c.complete as f64 / c.scenarios.max(1) as f64)))
            .collect()
    };
    let sweep_plot = swept.then(|| {
        view! {
            <LinePlot title="Completeness rate against the swept parameter".into() x_label="" y_label="complete"
                series=vec![("direct".into(), "a", rate("direct")), ("two-phase".into(), "b", rate("two-phase"))] testid="plot-sweep" />
        }
    });
    let rows = cases
        .iter()
        .map(|c| {
            let mean = if c.times_s.is_empty() {
                0.0
            } else {
                c.times_s.iter().sum::<f64>() / c.times_s.len() as f64
            };
            view! {
                <tr>
                    <td>{c.coordination.clone()}</td>
                    <td>{c.value.map_or("-".to_string(), |v| v.to_string())}</td>
                    <td>{c.scenarios}</td>
                    <td>{c.complete}</td>
                    <td>{c.field_alone}</td>
                    <td>{format!("{mean:.1}")}</td>
                </tr>
            }
        })
        .collect_view();
    view! {
        <div class="plots">
            <Histogram title="Modification rounds per scenario (Fig. 5)".into() x_label="rounds" bins=(0..6).map(|r| r.to_string()).collect() series=rounds testid="plot-rounds" />
            <Histogram title="Convergence time, direct against two-phase (Fig. 7)".into() x_label="s" bins=time_bins series=times testid="plot-times" />
            {sweep_plot}
        </div>
        <table class="cases" data-testid="cases">
            <thead><tr><th>"coordination"</th><th>"value"</th><th>"scenarios"</th><th>"complete"</th><th>"field alone"</th><th>"mean time (s)"</th></tr></thead>
            <tbody>{rows}</tbody>
        </table>
    }
}

/// The view.
#[component]
pub fn ExploreView() -> impl IntoView {
    let state = expect_context::<State>();
    let scenarios = RwSignal::new(10u32);
    let param = RwSignal::new(String::new());
    let values = RwSignal::new("1, 3, 6".to_string());
    let error = RwSignal::new(None::<String>);
    let run = move |_| {
        let sweep = if param.get_untracked().is_empty() {
            None
        } else {
            let parsed: Result<Vec<f64>, _> = values
                .get_untracked()
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect();
            match parsed {
                Ok(v) if !v.is_empty() => Some(Sweep {
                    param: param.get_untracked(),
                    values: v,
                }),
                _ => {
                    error.set(Some("values: numbers separated by commas".into()));
                    return;
                }
            }
        };
        error.set(None);
        state.run(
            "explore",
            Request::Explore {
                setup: state.setup.get_untracked(),
                scenarios: scenarios.get_untracked(),
                sweep,
            },
        );
    };
    let progress = move || {
        state.busy.get().map(|b| {
            let pct = 100.0 * b.done as f64 / b.total.max(1) as f64;
            view! {
                <div class="progress" data-testid="explore-progress">
                    <progress max="100" value=pct />
                    <span>{format!("{} of {}: {}", b.done, b.total, b.stage)}</span>
                    <button on:click=move |_| state.cancel()>"Cancel"</button>
                </div>
            }
        })
    };
    view! {
        <section class="explore">
            <h2>"Explore"</h2>
            <p class="note">"Runs scenarios from the planner's seed on, with the planner's layout, targets and parameters, each direct and two-phase."</p>
            <div class="explore-inputs">
                <label>"scenarios " <input type="number" min="1" max="10000" data-testid="explore-n" prop:value=move || scenarios.get().to_string()
                    on:change=move |e| { if let Ok(n) = event_target_value(&e).parse::<u32>() { scenarios.set(n.clamp(1, 10_000)) } } /></label>
                <label>" sweep "
                    <select prop:value=move || param.get() on:change=move |e| param.set(event_target_value(&e))>
                        <option value="">"nothing"</option>
                        <option value="l1">"λ1"</option>
                        <option value="l2">"λ2"</option>
                        <option value="l3">"λ3"</option>
                        <option value="envelope_mm">"D (mm)"</option>
                        <option value="safety_mm">"d (mm)"</option>
                        <option value="gain">"gain (1/s)"</option>
                        <option value="fibre_spacing_mm">"fibre spacing (mm)"</option>
                    </select>
                </label>
                <label>" values " <input type="text" prop:value=move || values.get() on:change=move |e| values.set(event_target_value(&e)) /></label>
                <button class="primary" data-testid="explore-run" disabled=move || state.busy.get().is_some() on:click=run>"Run"</button>
            </div>
            {progress}
            <Show when=move || error.get().is_some() || state.error.get().is_some()>
                <p class="error">{move || error.get().or_else(|| state.error.get())}</p>
            </Show>
            {move || state.explored.get().map(|cases| view! { <Figures cases=cases /> })}
        </section>
    }
}
