//! The planner's inputs: layout, targets, assignment, coordination and
//! the field's parameters (sliders with numbers and units), the Plan and
//! Cancel buttons and the worker's progress. Errors show by the input
//! they concern.

use csa_core::Coordination;
use csa_frontend::messages::{LayoutChoice, Request, Setup, TargetChoice};
use csa_frontend::work::{get_param, set_param};
use leptos::prelude::*;
use wasm_bindgen::JsCast;

use super::State;

/// A slider with its number, bound to one parameter of the setup.
#[component]
pub fn ParamInput(
    field: &'static str,
    label: &'static str,
    unit: &'static str,
    min: f64,
    max: f64,
    step: f64,
) -> impl IntoView {
    let state = expect_context::<State>();
    let value = move || state.setup.with(|s| get_param(s, field));
    let set = move |text: String| {
        if let Ok(v) = text.trim().parse::<f64>() {
            state.setup.update(|s| {
                let _ = set_param(s, field, v);
            });
        }
    };
    view! {
        <div class="param">
            <label for=format!("p-{field}")>{label}</label>
            <input type="range" min=min max=max step=step prop:value=move || value().to_string()
                on:input=move |e| set(event_target_value(&e)) />
            <input type="number" id=format!("p-{field}") data-testid=format!("param-{field}") step=step
                prop:value=move || value().to_string() on:change=move |e| set(event_target_value(&e)) />
            <span class="unit">{unit}</span>
        </div>
    }
}

/// Reads the first file of an `<input type=file>` change event.
pub fn read_file(e: web_sys::Event, done: impl FnOnce(String, String) + 'static) {
    let Some(input) = e
        .target()
        .and_then(|t| t.dyn_into::<web_sys::HtmlInputElement>().ok())
    else {
        return;
    };
    let Some(file) = input.files().and_then(|f| f.get(0)) else {
        return;
    };
    let name = file.name();
    wasm_bindgen_futures::spawn_local(async move {
        let text = wasm_bindgen_futures::JsFuture::from(file.text()).await;
        if let Some(text) = text.ok().and_then(|t| t.as_string()) {
            done(name, text);
        }
    });
}

/// The whole form.
#[component]
pub fn SetupForm() -> impl IntoView {
    let state = expect_context::<State>();
    let setup = state.setup;
    let layout_kind = move || {
        setup.with(|s| match s.layout {
            LayoutChoice::Bench => "bench",
            LayoutChoice::Hex { .. } => "hex",
            LayoutChoice::Csv { .. } => "file",
        })
    };
    let hex_n = RwSignal::new(setup.with_untracked(|s| match s.layout {
        LayoutChoice::Hex { n } => n,
        _ => 500,
    }));
    let on_layout = move |e: web_sys::Event| {
        let kind = event_target_value(&e);
        setup.update(|s| {
            s.disabled.clear();
            s.layout = match kind.as_str() {
                "hex" => LayoutChoice::Hex {
                    n: hex_n.get_untracked(),
                },
                _ => LayoutChoice::Bench,
            };
        });
    };
    let targets_kind = move || {
        setup.with(|s| match s.targets {
            TargetChoice::Uniform => "uniform",
            TargetChoice::Normal => "normal",
            TargetChoice::Catalog { .. } => "catalog",
        })
    };
    let catalog = RwSignal::new((150.0f64, 2.0f64, "apo".to_string()));
    let catalog_text = RwSignal::new(None::<(String, String)>);
    let apply_catalog = move || {
        if let Some((name, text)) = catalog_text.get_untracked() {
            let (ra_deg, dec_deg, plate_scale) = catalog.get_untracked();
            setup.update(|s| {
                s.targets = TargetChoice::Catalog {
                    name,
                    text,
                    ra_deg,
                    dec_deg,
                    plate_scale,
                }
            });
        }
    };
    let params_error = move || setup.with(|s| s.params.validate().err().map(|e| e.to_string()));
    let plane_error = move || setup.with(|s| csa_frontend::work::plane(s).err());
    let can_plan =
        move || params_error().is_none() && plane_error().is_none() && state.busy.get().is_none();
    let ops = expect_context::<super::ops::Ops>();
    let from_bench = RwSignal::new(true);
    let signed_in = move || ops.me.with(Option::is_some);
    let plan = move |_| {
        let mut s = setup.get_untracked();
        // Signed in, a plan starts where the bench is, so that the gateway
        // accepts it.
        if signed_in() && from_bench.get_untracked() {
            s.start = ops
                .bench
                .with_untracked(|b| b.as_ref().map(|b| b.positions.clone()));
        }
        state.run("plan", Request::Plan { setup: s });
    };
    let progress = move || {
        state.busy.get().map(|b| {
            let pct = 100.0 * b.done as f64 / b.total.max(1) as f64;
            let secs = (super::now_ms() - b.since_ms) / 1e3;
            view! {
                <div class="progress" data-testid="progress">
                    <progress max="100" value=pct />
                    <span>{format!("{}: {} ({:.0} %, {secs:.1} s)", b.what, b.stage, pct)}</span>
                    <button data-testid="cancel" on:click=move |_| state.cancel()>"Cancel"</button>
                </div>
            }
        })
    };
    view! {
        <form class="setup" on:submit=|e| e.prevent_default()>
            <fieldset>
                <legend>"Focal plane"</legend>
                <select data-testid="layout" prop:value=layout_kind on:change=on_layout>
                    <option value="bench">"the bench (19 robots)"</option>
                    <option value="hex">"hex lattice"</option>
                    <option value="file" disabled=true>"layout file (upload)"</option>
                </select>
                <Show when=move || layout_kind() == "hex">
                    <input type="number" data-testid="hex-n" min="1" max="20000" prop:value=move || hex_n.get().to_string()
                        on:change=move |e| {
                            if let Ok(n) = event_target_value(&e).trim().parse::<usize>() {
                                hex_n.set(n);
                                setup.update(|s| { s.disabled.clear(); s.layout = LayoutChoice::Hex { n } });
                            }
                        } />
                    <span class="unit">"robots"</span>
                </Show>
                <label class="file">"or a layout CSV: "
                    <input type="file" accept=".csv,text/csv" data-testid="layout-file" on:change=move |e| {
                        read_file(e, move |name, text| setup.update(|s| { s.disabled.clear(); s.layout = LayoutChoice::Csv { name, text } }))
                    } />
                </label>
                <Show when=move || plane_error().is_some()>
                    <p class="error" data-testid="layout-error">{plane_error}</p>
                </Show>
                <p class="note">{move || setup.with(|s| if s.disabled.is_empty() { "no robot disabled".to_string() } else { format!("disabled: {:?}", s.disabled) })}</p>
            </fieldset>
            <fieldset>
                <legend>"Targets"</legend>
                <select data-testid="targets" prop:value=targets_kind on:change=move |e| {
                    let v = event_target_value(&e);
                    setup.update(|s| s.targets = if v == "normal" { TargetChoice::Normal } else { TargetChoice::Uniform });
                }>
                    <option value="uniform">"uniform (the paper's disc)"</option>
                    <option value="normal">"normal"</option>
                    <option value="catalog" disabled=true>"catalog (upload)"</option>
                </select>
                <label>" seed "
                    <input type="number" data-testid="seed" min="0" prop:value=move || setup.with(|s| s.seed.to_string())
                        on:change=move |e| { if let Ok(v) = event_target_value(&e).trim().parse() { setup.update(|s| s.seed = v) } } />
                </label>
                <div class="catalog">
                    <label>"catalog CSV (ra,dec): "
                        <input type="file" accept=".csv,text/csv" data-testid="catalog-file" on:change=move |e| {
                            read_file(e, move |name, text| { catalog_text.set(Some((name, text))); apply_catalog(); })
                        } />
                    </label>
                    <label>" RA " <input type="number" step="0.01" prop:value=move || catalog.get().0.to_string()
                        on:change=move |e| { if let Ok(v) = event_target_value(&e).parse() { catalog.update(|c| c.0 = v); apply_catalog(); } } /> " deg"</label>
                    <label>" Dec " <input type="number" step="0.01" prop:value=move || catalog.get().1.to_string()
                        on:change=move |e| { if let Ok(v) = event_target_value(&e).parse() { catalog.update(|c| c.1 = v); apply_catalog(); } } /> " deg"</label>
                    <label>" plate scale "
                        <select prop:value=move || catalog.get().2 on:change=move |e| { let v = event_target_value(&e); catalog.update(|c| c.2 = v); apply_catalog(); }>
                            <option value="apo">"APO"</option>
                            <option value="lco">"LCO"</option>
                        </select>
                    </label>
                </div>
            </fieldset>
            <fieldset>
                <legend>"Assignment and coordination"</legend>
                <select data-testid="strategy" prop:value=move || setup.with(|s| s.strategy.clone())
                    on:change=move |e| { let v = event_target_value(&e); setup.update(|s| s.strategy = v) }>
                    <option value="optimal">"optimal"</option>
                    <option value="nearest">"nearest"</option>
                    <option value="max-distribution">"max-distribution"</option>
                </select>
                <ParamInput field="fibre_spacing_mm" label="fibre spacing" unit="mm" min=0.0 max=15.0 step=0.5 />
                <select data-testid="coordination" prop:value=move || setup.with(|s| if s.coordination == Coordination::Direct { "direct" } else { "two-phase" })
                    on:change=move |e| { let v = event_target_value(&e); setup.update(|s| s.coordination = if v == "two-phase" { Coordination::TwoPhase } else { Coordination::Direct }) }>
                    <option value="direct">"direct"</option>
                    <option value="two-phase">"two-phase (fold first)"</option>
                </select>
                <label title="Off: the plan is the potential field's alone, to see what the paper's method does by itself">
                    <input type="checkbox" data-testid="fallback" prop:checked=move || setup.with(|s| s.params.fallback)
                        on:change=move |_| setup.update(|s| s.params.fallback = !s.params.fallback) />
                    " fallback for robots the field leaves short"
                </label>
                <label title="When the fallback would fold every robot anyway, plan it from the start configuration instead of from where the field stopped (off: always from where the field stopped)">
                    <input type="checkbox" data-testid="fallback-from-start" prop:checked=move || setup.with(|s| s.params.fallback_from_start)
                        on:change=move |_| setup.update(|s| s.params.fallback_from_start = !s.params.fallback_from_start) />
                    " fallback from the start when it refolds every robot"
                </label>
                <label title="Once every robot has a path, each may cut its waits and go straight to its target where that stays clear of everything moving around it, and the last to arrive may take a faster path through joint space and time around the others (off: the paths as the field and the fallback made them)">
                    <input type="checkbox" data-testid="straight-finish" prop:checked=move || setup.with(|s| s.params.straight_finish)
                        on:change=move |_| setup.update(|s| s.params.straight_finish = !s.params.straight_finish) />
                    " straight finishes and detours"
                </label>
            </fieldset>
            <fieldset>
                <legend>"Field parameters"</legend>
                <ParamInput field="l1" label="λ1 attractive" unit="" min=0.01 max=5.0 step=0.01 />
                <ParamInput field="l2" label="λ2 repulsive" unit="" min=0.0 max=20.0 step=0.1 />
                <ParamInput field="l3" label="λ3 cooperative" unit="" min=0.0 max=2.0 step=0.01 />
                <ParamInput field="envelope_mm" label="D envelope" unit="mm" min=1.0 max=15.0 step=0.1 />
                <ParamInput field="safety_mm" label="d safety" unit="mm" min=0.5 max=15.0 step=0.1 />
                <Show when=move || params_error().is_some()>
                    <p class="error" data-testid="params-error">{params_error}</p>
                </Show>
                <ParamInput field="gain" label="gain" unit="1/s" min=0.5 max=20.0 step=0.5 />
                <ParamInput field="time_step_s" label="time step" unit="s" min=0.05 max=1.0 step=0.05 />
                <ParamInput field="sub_steps" label="sub-steps" unit="" min=1.0 max=40.0 step=1.0 />
                <ParamInput field="alpha_speed_dps" label="α speed" unit="deg/s" min=1.0 max=30.0 step=0.5 />
                <ParamInput field="beta_speed_dps" label="β speed" unit="deg/s" min=1.0 max=30.0 step=0.5 />
            </fieldset>
            <Show when=signed_in>
                <label class="from-bench"><input type="checkbox" data-testid="from-bench" prop:checked=move || from_bench.get()
                    on:change=move |_| from_bench.update(|v| *v = !*v) />" start from the bench's current positions (needed to submit)"</label>
            </Show>
            <div class="actions">
                <button class="primary" data-testid="plan" disabled=move || !can_plan() on:click=plan>"Plan"</button>
                <button on:click=move |_| { setup.set(Setup::default()); hex_n.set(500); }>"Defaults"</button>
            </div>
            {progress}
            <Show when=move || state.error.get().is_some()>
                <p class="error" data-testid="error">{move || state.error.get()}</p>
            </Show>
        </form>
    }
}
