//! A plan's results: complete or not, robots arrived, coordination time
//! against the lower bound, minimum clearance, modification rounds, the
//! browser's planning time; and the numbers of the selected neighbourhood.

use leptos::prelude::*;

use super::State;

/// The results panel.
#[component]
pub fn Results() -> impl IntoView {
    let state = expect_context::<State>();
    let summary = move || {
        state.planned.get().map(|p| {
            let o = &p.document.plan.outcome;
            let v = &p.document.plan.verification;
            let risky = p.verdicts.iter().filter(|v| !v.complete).count();
            let repaired = p.rounds.iter().filter(|&&r| r > 0).count() - risky.min(p.rounds.iter().filter(|&&r| r > 0).count());
            let clearance = if v.min_clearance_mm.is_finite() { format!("{:.3} mm", v.min_clearance_mm) } else { "nothing can touch".into() };
            let browser = state.browser_ms.get().map_or(String::new(), |ms| format!("{ms:.0} ms"));
            view! {
                <dl class="results" data-testid="results">
                    <dt>"complete"</dt>
                    <dd data-testid="complete" class=if o.complete { "good" } else { "bad" }>{if o.complete { "yes" } else { "no" }}</dd>
                    <dt>"robots on target"</dt><dd data-testid="arrived">{format!("{} of {}", o.arrived, p.document.robots.len())}</dd>
                    <dt>"verified"</dt><dd data-testid="verified" class=if v.ok { "good" } else { "bad" }>{if v.ok { "no collision, ranges and speeds kept".to_string() } else { format!("{} violation(s)", v.violations.len()) }}</dd>
                    <dt>"coordination time"</dt><dd>{format!("{:.1} s, lower bound {:.1} s ({:.2}x)", o.coordination_time_s, o.lower_bound_s, o.time_ratio)}</dd>
                    <dt>"minimum clearance"</dt><dd data-testid="clearance">{clearance}</dd>
                    <dt>"modification rounds"</dt><dd>{format!("{} (most in a neighbourhood); {} repaired, {} still at risk", o.modification_rounds, repaired, risky)}</dd>
                    <dt>"fallback"</dt><dd>{if o.fallback_waves == 0 { "not needed: the field alone".to_string() } else if o.fallback_from_start { format!("{} waves, from the start (the field's motion dropped)", o.fallback_waves) } else { format!("{} waves", o.fallback_waves) }}</dd>
                    <dt>"assignment"</dt><dd data-testid="revisions">{match p.revisions.last() { None => "as first matched".to_string(), Some(r) => format!("revised {} time(s), {} robot-target pair(s) struck: {} targets observed{}", p.revisions.len(), r.struck.len(), r.observed, if r.complete { ", complete" } else { "" }) }}</dd>
                    <dt>"planned in this browser"</dt><dd data-testid="browser-ms">{browser}</dd>
                    <dt>"of which the CSA and verification"</dt><dd data-testid="planning-ms">{format!("{:.0} ms (assignment {:.0} ms)", p.planning_ms, p.assignment_ms)}</dd>
                </dl>
            }
        })
    };
    let condition = expect_context::<super::Condition>().0;
    let live = move || {
        condition.with(|c| {
            c.as_ref().map(|c| {
                let n = c.verdicts.len();
                let given = c.rounds.iter().zip(&c.verdicts).filter(|(r, v)| **r == 0 && v.complete).count();
                let repaired = c.rounds.iter().zip(&c.verdicts).filter(|(r, v)| **r > 0 && v.complete).count();
                format!("with the parameters as they are now: {given} of {n} neighbourhoods complete as given, {repaired} after modification rounds, {} not complete", n - given - repaired)
            })
        })
    };
    let selected = move || {
        let i = state.selected.get()?;
        let p = state.planned.get()?;
        let v = p.verdicts.get(i)?.clone();
        let rounds = p.rounds.get(i).copied().unwrap_or(0);
        let members: Vec<String> = v.members.iter().map(u32::to_string).collect();
        let lambda: Vec<String> = v.lambda.iter().map(|x| format!("{x:.3}")).collect();
        let theta: Vec<String> = v
            .theta
            .iter()
            .map(|t| format!("({:.2}, {:.2})", t[0], t[1]))
            .collect();
        Some(view! {
            <div class="neighbourhood" data-testid="neighbourhood">
                <h3>{format!("Neighbourhood of robot {}", v.centre)}</h3>
                <p>{format!("{} after {rounds} modification round(s)", if v.complete { "complete" } else { "NOT complete" })}</p>
                <p>{format!("members {}", members.join(", "))}</p>
                <p>{format!("Λ diagonal [{}]", lambda.join(", "))}</p>
                <p>{format!("Θ (mm) {}", theta.join(" "))}</p>
                <p>{format!("residual {:.4} mm · smallest eigenvalue of Λ + Γ {:.4}", v.residual_mm, v.min_eigenvalue)}</p>
                <button on:click=move |_| state.selected.set(None)>"Close"</button>
            </div>
        })
    };
    view! {
        <section class="panel">
            <h2>"Results"</h2>
            {move || if state.planned.get().is_none() { Some(view! { <p class="note">"Plan to see the results."</p> }) } else { None }}
            {summary}
            {move || live().map(|t| view! { <p class="note" data-testid="live-condition">{t}</p> })}
            {selected}
            <p class="legend"><span class="swatch ok"></span>" complete as given " <span class="swatch repaired"></span>" complete after modification rounds " <span class="swatch risk"></span>" not complete"</p>
        </section>
    }
}
