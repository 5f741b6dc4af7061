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

/// A file named `...-name` holding `text`, removed when the test ends.
fn temp_file(name: &str, text: &str) -> tempfile::TempPath {
    let file = tempfile::Builder::new()
        .prefix("csa-cli-")
        .suffix(&format!("-{name}"))
        .tempfile()
        .unwrap();
    std::fs::write(file.path(), text).unwrap();
    file.into_temp_path()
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

/// A fresh directory for one test's files, removed when the test ends.
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("csa-cli-{name}-"))
        .tempdir()
        .unwrap()
}

/// A results file's records without their wall-clock times, in suite order.
fn records(path: &std::path::Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut rs: Vec<serde_json::Value> = text
        .lines()
        .skip(1)
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("timing");
            v
        })
        .collect();
    rs.sort_by_key(|r| (r["case"].as_str().unwrap().to_string(), r["seed"].as_u64()));
    rs
}

#[test]
fn plan_prints_the_fields_users_script_against_and_its_file_checks() {
    let tmp = temp_dir("plan");
    let dir = tmp.path();
    let out = dir.join("plan.json");
    let fps = dir.join("moves.json");
    let (code, stdout, err) = csa(&[
        "plan",
        "--layout",
        "bench19",
        "--seed",
        "1",
        "--json",
        "--out",
        out.to_str().unwrap(),
        "--fps",
        fps.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["robots"], 19);
    assert_eq!(v["targets_assigned"], 19);
    assert_eq!(v["complete"], true);
    assert_eq!(v["arrived"], 19);
    assert_eq!(v["collisions"], 0);
    for key in [
        "min_clearance_mm",
        "coordination_time_s",
        "lower_bound_s",
        "planning_ms",
    ] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {v}");
    }
    assert!(v["modification_rounds"].as_u64().is_some_and(|r| r <= 5));
    assert!(
        v["coordination_time_s"].as_f64() >= v["lower_bound_s"].as_f64(),
        "{v}"
    );
    // The plan file and the controller file verify on the plane they were made for.
    for file in [&out, &fps] {
        let (code, stdout, err) = csa(&["check", file.to_str().unwrap(), "--layout", "bench19"]);
        assert_eq!(code, 0, "{stdout}{err}");
        assert!(stdout.trim_end().ends_with("ok"), "{stdout}");
    }
    let (code, _, err) = csa(&["check", out.to_str().unwrap(), "--layout", "hex:20"]);
    assert_eq!(code, 2);
    assert!(err.contains("made for another plane"), "{err}");
    // Tampered: robot 1's alpha jumps 90 degrees in a quarter of a second.
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let robot = doc["plan"]["trajectory"]["robots"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|r| r["robot"] == 1)
        .unwrap();
    let points = robot["alpha"]["points"].as_array_mut().unwrap();
    let (t0, a0) = (
        points[0][0].as_f64().unwrap(),
        points[0][1].as_f64().unwrap(),
    );
    points.insert(1, serde_json::json!([t0 + 0.25, a0 + 90.0]));
    // Points it overtakes go (the path may start moving at once).
    while points.len() > 2 && points[2][0].as_f64().unwrap() <= t0 + 0.25 {
        points.remove(2);
    }
    let tampered = dir.join("tampered.json");
    std::fs::write(&tampered, doc.to_string()).unwrap();
    let (code, stdout, _) = csa(&[
        "check",
        tampered.to_str().unwrap(),
        "--layout",
        "bench19",
        "--json",
    ]);
    assert_eq!(code, 1, "{stdout}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(
        report["violations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v["kind"] == "speed" && v["robot"] == 1),
        "{report}"
    );
    // Bad parameters: one line, exit 2, nothing written.
    let params = temp_file("params.toml", "l1 = 1.0\nlambda9 = 2.0\n");
    let never = dir.join("never.json");
    let (code, _, err) = csa(&[
        "plan",
        "--params",
        params.to_str().unwrap(),
        "--out",
        never.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown field `lambda9`"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!never.exists());
}

#[test]
fn an_interrupted_experiment_resumes_to_the_uninterrupted_results() {
    let tmp = temp_dir("resume");
    let dir = tmp.path();
    let whole = dir.join("whole.jsonl");
    let cut = dir.join("cut.jsonl");
    let run = |out: &std::path::Path| {
        csa(&[
            "experiment",
            "bench19",
            "--layout",
            "hex:7",
            "--trials",
            "4",
            "--threads",
            "1",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
    };
    let (code, _, err) = run(&whole);
    assert_eq!(code, 0, "{err}");
    // Interrupt a run once it has recorded a scenario.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_csa"))
        .args([
            "experiment",
            "bench19",
            "--layout",
            "hex:7",
            "--trials",
            "4",
            "--threads",
            "1",
            "--out",
            cut.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&cut).map_or(0, |t| t.lines().count()) < 2 {
        assert!(started.elapsed().as_secs() < 120, "no scenario recorded");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let recorded = std::fs::read_to_string(&cut).unwrap().lines().count() - 1;
    // And a write cut in the middle of a line.
    let mut text = std::fs::read_to_string(&cut).unwrap();
    if text.ends_with('\n') {
        text.push_str(r#"{"case":"hex:7","seed":3,"rob"#);
    }
    std::fs::write(&cut, text).unwrap();
    let (code, stdout, err) = run(&cut);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["cases"][0]["scenarios"], 4);
    assert_eq!(
        records(&cut),
        records(&whole),
        "{recorded} recorded before the kill"
    );
    // The same file under other options is refused, and left alone.
    let before = std::fs::read_to_string(&cut).unwrap();
    let (code, _, err) = csa(&[
        "experiment",
        "bench19",
        "--layout",
        "hex:7",
        "--trials",
        "5",
        "--out",
        cut.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("holds another run"), "{err}");
    assert_eq!(std::fs::read_to_string(&cut).unwrap(), before);
}

#[test]
fn two_shards_merged_equal_the_unsplit_run() {
    let tmp = temp_dir("shards");
    let dir = tmp.path();
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let experiment = |extra: &[&str], out: &str| {
        let seed = if extra.contains(&"--seed") {
            vec![]
        } else {
            vec!["--seed", "8"]
        };
        let mut args = vec![
            "experiment",
            "distributions",
            "--layout",
            "hex:7",
            "--trials",
            "2",
            "--out",
            out,
            "--json",
        ];
        args.extend_from_slice(extra);
        args.extend_from_slice(&seed);
        let (code, stdout, err) = csa(&args);
        assert_eq!(code, 0, "{err}");
        stdout
    };
    let unsplit = experiment(&[], &path("all.jsonl"));
    experiment(&["--shard", "1/2"], &path("s1.jsonl"));
    experiment(&["--shard", "2/2"], &path("s2.jsonl"));
    let report = dir.join("report");
    let (code, merged, err) = csa(&[
        "merge",
        &path("s2.jsonl"),
        &path("s1.jsonl"),
        "--out",
        &path("merged.jsonl"),
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        records(&dir.join("merged.jsonl")),
        records(&dir.join("all.jsonl"))
    );
    assert_eq!(
        records(&dir.join("all.jsonl")).len(),
        4,
        "2 cases x 2 trials"
    );
    // The summaries agree but for wall-clock times and the file name.
    let strip = |text: &str| {
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        v.as_object_mut().unwrap().remove("file");
        for c in v["cases"].as_array_mut().unwrap() {
            c.as_object_mut().unwrap().remove("median_ms");
        }
        v
    };
    assert_eq!(strip(&merged), strip(&unsplit));
    let md = std::fs::read_to_string(report.join("README.md")).unwrap();
    assert!(md.contains("| uniform | measured | 2 |"), "{md}");
    for svg in [
        "rounds.svg",
        "dl.svg",
        "convergence.svg",
        "completeness.svg",
    ] {
        let text = std::fs::read_to_string(report.join(svg)).unwrap();
        assert!(text.starts_with("<svg") && text.contains("</svg>"), "{svg}");
    }
    // A shard of another run does not merge.
    experiment(&["--shard", "1/2", "--seed", "9"], &path("other.jsonl"));
    let (code, _, err) = csa(&[
        "merge",
        &path("s1.jsonl"),
        &path("other.jsonl"),
        "--out",
        &path("bad.jsonl"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("another run"), "{err}");
    assert!(!dir.join("bad.jsonl").exists());
}

#[test]
fn experiment_inputs_are_checked_before_any_file_is_written() {
    let tmp = temp_dir("inputs");
    let dir = tmp.path();
    let out = dir.join("x.jsonl");
    for (args, message) in [
        (vec!["experiment", "tables"], "unknown suite"),
        (vec!["experiment", "bench19", "--shard", "3/2"], "--shard"),
        (
            vec!["experiment", "bench19", "--mode", "fast"],
            "unknown mode",
        ),
        (
            vec!["experiment", "populations", "--layout", "hex:7"],
            "give --sizes",
        ),
        (
            vec!["experiment", "bench19", "--layout", "/no/such.csv"],
            "/no/such.csv",
        ),
        (
            vec!["experiment", "bench19", "--trials", "1000000000000"],
            "--trials",
        ),
        (
            vec!["experiment", "bench19", "--seed", "18446744073709551615"],
            "largest seed",
        ),
        (
            vec!["experiment", "bench19", "--envelope", "NaN"],
            "--envelope",
        ),
        (vec!["experiment", "bench19", "--envelope=-1"], "--envelope"),
    ] {
        let mut args = args.clone();
        args.extend(["--out", out.to_str().unwrap()]);
        let (code, _, err) = csa(&args);
        assert_eq!(code, 2, "{args:?}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists(), "{args:?}");
    }
}

#[test]
fn the_experiment_envelope_keeps_adjacent_targets_apart() {
    let tmp = temp_dir("envelope");
    let dir = tmp.path();
    let held = |extra: &[&str], name: &str| {
        let out = dir.join(name);
        let mut args = vec![
            "experiment",
            "bench19",
            "--mode",
            "condition",
            "--trials",
            "20",
            "--threads",
            "1",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let (code, stdout, err) = csa(&args);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        (v["header"]["envelope_mm"].as_f64().unwrap(), out)
    };
    let (five_mm, five) = held(&["--envelope", "5"], "5.jsonl");
    let (default_mm, seven) = held(&[], "7.jsonl");
    assert_eq!((five_mm, default_mm), (5.0, 7.0));
    // The condition fails where adjacent targets are inside the field's
    // 7 mm envelope; drawn and assigned 7 mm apart, far fewer are.
    let unrepaired = |path: &std::path::Path| -> u64 {
        records(path)
            .iter()
            .map(|r| r["unrepaired_neighbourhoods"].as_u64().unwrap())
            .sum()
    };
    assert!(
        unrepaired(&seven) * 4 < unrepaired(&five),
        "{} against {}",
        unrepaired(&seven),
        unrepaired(&five)
    );
    // A file from before the option (no envelope in its header) is a run
    // at 5 mm, the default then, and resumes as such.
    let text = std::fs::read_to_string(&five).unwrap();
    let old = text.replacen(",\"envelope_mm\":5.0", "", 1);
    assert_ne!(old, text);
    std::fs::write(&five, &old).unwrap();
    held(&["--envelope", "5"], "5.jsonl");
    assert_eq!(std::fs::read_to_string(&five).unwrap(), old);
}

#[test]
fn bench_reports_each_stage_with_its_scaling() {
    let (code, out, err) = csa(&["bench", "--sizes", "7,19", "--repeats", "1", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let sizes = v["sizes"].as_array().unwrap();
    assert_eq!(sizes.len(), 2);
    assert_eq!(sizes[1]["robots"], 19);
    for stage in ["assign", "condition", "plan"] {
        assert!(
            sizes[1][stage]["ms"].as_f64().is_some_and(|ms| ms > 0.0),
            "{v}"
        );
        assert!(
            sizes[1][stage]["peak_bytes"]
                .as_u64()
                .is_some_and(|b| b > 0),
            "{v}"
        );
    }
    assert!(v["scaling"][2]["time_exponent"].as_f64().is_some(), "{v}");
    let (code, _, err) = csa(&["bench", "--sizes", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("--sizes"), "{err}");
}

#[test]
fn every_subcommand_help_has_an_example() {
    for sub in [
        "layout",
        "assign",
        "plan",
        "check",
        "experiment",
        "merge",
        "bench",
    ] {
        let (code, out, _) = csa(&[sub, "--help"]);
        assert_eq!(code, 0, "{sub}");
        assert!(out.contains("Examples:\n  csa "), "{sub}: {out}");
    }
}

#[test]
fn the_slurm_scripts_run_shards_and_merge_them() {
    let tmp = temp_dir("slurm");
    let dir = tmp.path();
    let scripts = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/slurm");
    let script = |name: &str, task: Option<u32>| {
        let mut c = Command::new("bash");
        c.arg(scripts.join(name))
            .current_dir(dir)
            .env("CSA", env!("CARGO_BIN_EXE_csa"))
            .env("SUITE", "coordination")
            .env("TRIALS", "2")
            .env("SEED", "8")
            .env("EXTRA", "--layout hex:7")
            .env("OUT", dir.join("results"));
        if let Some(k) = task {
            c.env("SLURM_ARRAY_TASK_ID", k.to_string())
                .env("SLURM_ARRAY_TASK_COUNT", "3")
                .env("SLURM_ARRAY_TASK_MIN", "1")
                .env("SLURM_CPUS_PER_TASK", "1");
        }
        let out = c.output().unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    for k in 1..=3 {
        script("experiment.sbatch", Some(k));
    }
    script("merge.sbatch", None);
    let merged = records(&dir.join("results/coordination.jsonl"));
    assert_eq!(merged.len(), 4, "2 cases x 2 trials");
    assert!(dir.join("results/coordination-report/README.md").exists());
}
