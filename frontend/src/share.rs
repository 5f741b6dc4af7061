//! The shareable state: a page's URL query carries the layout, the seed and
//! the parameters, so that a link reproduces a scenario. Uploaded files
//! stay in the browser that opened them (the URL names only built-in
//! layouts and distributions).

use csa_core::Coordination;

use crate::messages::{LayoutChoice, Setup, TargetChoice};
use crate::work::{get_param as param, set_param};

/// Query keys of the parameters, with the field they set.
const PARAMS: &[(&str, &str)] = &[
    ("l1", "l1"),
    ("l2", "l2"),
    ("l3", "l3"),
    ("D", "envelope_mm"),
    ("d", "safety_mm"),
    ("gain", "gain"),
    ("dt", "time_step_s"),
    ("sub", "sub_steps"),
    ("hold", "hold_margin_mm"),
    ("tol", "arrival_tolerance_deg"),
    ("tmax", "max_time_s"),
    ("ctol", "completeness_tolerance_mm"),
    ("stuck", "deadlock_s"),
    ("fallback", "fallback"),
    ("restart", "fallback_from_start"),
    ("straight", "straight_finish"),
    ("va", "alpha_speed_dps"),
    ("vb", "beta_speed_dps"),
    ("spacing", "fibre_spacing_mm"),
];

/// The query for `setup` (without `?`): only what differs from the
/// defaults, so links stay short.
pub fn to_query(setup: &Setup) -> String {
    let d = Setup::default();
    let mut parts = Vec::new();
    match &setup.layout {
        LayoutChoice::Bench => {}
        LayoutChoice::Hex { n } => parts.push(format!("layout=hex:{n}")),
        LayoutChoice::Csv { .. } => parts.push("layout=file".into()),
    }
    if !setup.disabled.is_empty() {
        let ids: Vec<String> = setup.disabled.iter().map(u32::to_string).collect();
        parts.push(format!("disabled={}", ids.join(",")));
    }
    match &setup.targets {
        TargetChoice::Uniform => {}
        TargetChoice::Normal => parts.push("targets=normal".into()),
        TargetChoice::Catalog { .. } => parts.push("targets=catalog".into()),
    }
    parts.push(format!("seed={}", setup.seed));
    if setup.strategy != d.strategy {
        parts.push(format!("assignment={}", setup.strategy));
    }
    if setup.coordination == Coordination::TwoPhase {
        parts.push("coordination=two-phase".into());
    }
    for (key, field) in PARAMS {
        let v = param(setup, field);
        if v != param(&d, field) {
            parts.push(format!("{key}={v}"));
        }
    }
    parts.join("&")
}

/// The setup a query describes, and what in it could not be used (each
/// problem named; the rest applies).
pub fn from_query(query: &str) -> (Setup, Vec<String>) {
    let mut s = Setup::default();
    let mut problems = Vec::new();
    for pair in query
        .trim_start_matches('?')
        .split('&')
        .filter(|p| !p.is_empty())
    {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let value = value.replace("%2C", ",").replace("%3A", ":");
        let mut bad = || problems.push(format!("{key}={value} in the link is not understood"));
        match key {
            "layout" => match value.as_str() {
                "bench19" => s.layout = LayoutChoice::Bench,
                v => match v.strip_prefix("hex:").and_then(|n| n.parse().ok()) {
                    Some(n) => s.layout = LayoutChoice::Hex { n },
                    None => bad(),
                },
            },
            "disabled" => match value
                .split(',')
                .map(str::parse)
                .collect::<Result<Vec<u32>, _>>()
            {
                Ok(ids) => s.disabled = ids,
                Err(_) => bad(),
            },
            "targets" => match value.as_str() {
                "uniform" => s.targets = TargetChoice::Uniform,
                "normal" => s.targets = TargetChoice::Normal,
                _ => bad(),
            },
            "seed" => match value.parse() {
                Ok(v) => s.seed = v,
                Err(_) => bad(),
            },
            "assignment" => s.strategy = value.clone(),
            "coordination" => match value.as_str() {
                "direct" => s.coordination = Coordination::Direct,
                "two-phase" => s.coordination = Coordination::TwoPhase,
                _ => bad(),
            },
            _ => match (PARAMS.iter().find(|(k, _)| *k == key), value.parse::<f64>()) {
                (Some((_, field)), Ok(v)) if v.is_finite() => {
                    let _ = set_param(&mut s, field, v);
                }
                _ => bad(),
            },
        }
    }
    (s, problems)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_link_reproduces_the_setup() {
        let mut s = Setup {
            layout: LayoutChoice::Hex { n: 500 },
            disabled: vec![3, 7],
            targets: TargetChoice::Normal,
            seed: 42,
            coordination: Coordination::TwoPhase,
            ..Setup::default()
        };
        s.params.l2 = 5.5;
        s.params.safety_mm = 3.5;
        s.speeds_dps.1 = 10.0;
        s.params.fallback = false;
        s.params.fallback_from_start = false;
        s.params.straight_finish = false;
        s.fibre_spacing_mm = 5.0;
        let q = to_query(&s);
        assert_eq!(
            q,
            "layout=hex:500&disabled=3,7&targets=normal&seed=42&coordination=two-phase&l2=5.5&d=3.5&fallback=0&restart=0&straight=0&vb=10&spacing=5"
        );
        let (back, problems) = from_query(&format!("?{q}"));
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(back, s);
        let (_, problems) = from_query("seed=x&l9=1&layout=hex:3");
        assert_eq!(problems.len(), 2, "{problems:?}");
    }
}
