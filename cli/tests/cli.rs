//! The `csa` binary as a user runs it.

use std::process::Command;

fn csa(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_csa"))
        .args(args)
        .output()
        .expect("csa runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("csa-cli-{}-{name}", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn check_passes_a_safe_file_and_fails_a_colliding_one() {
    // The centre robot turns its folded arm: safe.
    let safe = temp_file(
        "safe.json",
        r#"{"1":{"alpha":[[0,0],[90,7.5]],"beta":[[180,0]]}}"#,
    );
    let (code, out, _) = csa(&["check", safe.to_str().unwrap(), "--layout", "bench19"]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("minimum clearance 3.400 mm") && out.trim_end().ends_with("ok"),
        "{out}"
    );
    // Robots 1 and 2 unfold towards each other.
    let bad = temp_file(
        "bad.json",
        r#"{"1":{"alpha":[[0,0]],"beta":[[180,0],[0,15]]},"2":{"alpha":[[0,0],[180,15]],"beta":[[180,0],[0,15]]}}"#,
    );
    let (code, out, _) = csa(&[
        "check",
        bad.to_str().unwrap(),
        "--layout",
        "bench19",
        "--json",
    ]);
    assert_eq!(code, 1, "{out}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["ok"], false);
    let v = &report["violations"][0];
    assert_eq!(
        (v["kind"].as_str(), v["a"].as_u64(), v["b"].as_u64()),
        (Some("collision"), Some(1), Some(2))
    );
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let broken = temp_file(
        "broken.json",
        r#"{"1":{"alpha":[[0,0],[5,3],[7,1]],"beta":[[180,0]]}}"#,
    );
    let (code, _, err) = csa(&["check", broken.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("positioner 1 alpha: times do not increase"),
        "{err}"
    );
    let (code, _, err) = csa(&["check", "/no/such/file.json"]);
    assert_eq!(code, 2);
    assert!(err.starts_with("csa: /no/such/file.json:"), "{err}");
    let (code, _, err) = csa(&["layout", "hex:zero"]);
    assert_eq!(code, 2);
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn assign_prints_the_fields_users_script_against() {
    let (code, out, _) = csa(&["assign", "--layout", "bench19", "--seed", "3", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["robots"], 19);
    assert_eq!(v["collisions"], 0);
    assert!(v["targets_assigned"].as_u64().unwrap() >= 17);
    assert!(v["source"]["fingerprint"].as_str().unwrap().len() == 16);
}

#[test]
fn experiment_reports_completeness_safety_and_the_condition() {
    let (code, out, err) = csa(&[
        "experiment",
        "--layout",
        "hex:7",
        "--scenarios",
        "2",
        "--seed",
        "8",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["robots"], 7);
    assert_eq!(v["scenarios"], 2);
    assert_eq!(v["unsafe"], 0);
    let rounds: u64 = v["modification_rounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_u64().unwrap())
        .sum();
    assert_eq!(rounds, 2, "one entry per scenario");
    let m = &v["neighbourhood_confusion"];
    let cells: u64 = ["predicted_complete", "predicted_incomplete"]
        .iter()
        .flat_map(|p| ["field_complete", "field_incomplete"].map(|f| m[p][f].as_u64().unwrap()))
        .sum();
    assert_eq!(cells, 14, "one verdict per neighbourhood and scenario");
    let (code, _, err) = csa(&["experiment", "--coordination", "sideways"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown coordination"), "{err}");
}
