//! Dispatch to the simulated bench over its CAN frames, with injected
//! faults: a real gateway, real clients.

mod support;

use std::process::Command;
use std::time::{Duration, Instant};

use csa_can::sim::{DroppedFrames, Faults, InjectedCollision, SlowReplies};
use csa_core::api::{ClientMessage, DispatchState, ServerMessage};
use csa_core::scenario::{Scenario, ScenarioSpec, StartKind};
use csa_core::{AssignmentOptions, CapfParams, Configuration, Coordination, PlanDocument, assign};
use support::*;

/// A planned, verified bench scenario from folded where every robot moves.
fn scenario_plan(seed: u64) -> (String, Configuration) {
    let plane = bench_plane();
    let mut spec = ScenarioSpec::uniform(&plane, seed);
    spec.start = StartKind::Folded;
    let s = Scenario::generate(&plane, &spec).unwrap();
    let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
    let goal = a.final_configuration();
    let params = CapfParams::default();
    let p = csa_core::plan(&plane, &s.start, &goal, Coordination::Direct, &params).unwrap();
    assert!(p.outcome.complete && p.verification.ok);
    let doc = PlanDocument::new(&plane, &s.start, &goal, Coordination::Direct, &params, p);
    (doc.to_json(), goal)
}

fn fast_timing(c: &mut csa_gateway::Config) {
    c.timing.command_timeout_s = 0.5;
    c.timing.status_timeout_s = 0.5;
    c.timing.start_timeout_s = 0.5;
}

/// Submits, approves and dispatches `plan`; the operator's client.
async fn dispatched(gw: &Running, plan: &str) -> (Client, u64) {
    let mut operator = gw.client("operator").await;
    let mut approver = gw.client("approver").await;
    let id = submit_approve_dispatch(&mut operator, &mut approver, plan).await;
    (operator, id)
}

async fn final_state(c: &mut Client) -> csa_core::api::DispatchRecord {
    let m = c
        .wait_for(|m| matches!(m, ServerMessage::DispatchProgress { dispatch, .. } if dispatch.state.is_final()))
        .await;
    let ServerMessage::DispatchProgress { dispatch, .. } = m else {
        unreachable!()
    };
    dispatch
}

#[tokio::test]
async fn a_verified_bench_plan_ends_with_every_robot_on_target() {
    let gw = start_with(|c| c.sim_speed = 40.0).await;
    let (plan, goal) = scenario_plan(5);
    let (mut operator, id) = dispatched(&gw, &plan).await;
    operator
        .wait_for(|m| matches!(m, ServerMessage::DispatchProgress { dispatch, .. } if dispatch.state == DispatchState::Moving))
        .await;
    let moving_since = Instant::now();
    let mut telemetry = 0;
    let done = loop {
        match operator.next().await {
            ServerMessage::Telemetry { bench } if bench.moving => telemetry += 1,
            ServerMessage::DispatchProgress { dispatch, .. } if dispatch.state.is_final() => {
                break dispatch;
            }
            _ => {}
        }
    };
    let seconds = moving_since.elapsed().as_secs_f64();
    assert_eq!(done.state, DispatchState::Completed, "{}", done.reason);
    let rate = telemetry as f64 / seconds;
    eprintln!("telemetry: {telemetry} reports in {seconds:.2} s of motion = {rate:.1} Hz");
    assert!(rate >= 5.0, "telemetry at {rate:.1} Hz");
    let (_, bench) = get(gw.addr, &operator.cookie, "/api/bench").await;
    for (i, want) in goal.angles.iter().enumerate() {
        let a = bench["positions"][i]["alpha"].as_f64().unwrap();
        let b = bench["positions"][i]["beta"].as_f64().unwrap();
        assert!(
            (a - want.alpha).abs() <= 0.1 && (b - want.beta).abs() <= 0.1,
            "robot {} at ({a}, {b}), target ({}, {})",
            i + 1,
            want.alpha,
            want.beta
        );
    }
    let (_, dispatches) = get(
        gw.addr,
        &operator.cookie,
        &format!("/api/dispatches?plan={id}"),
    )
    .await;
    assert_eq!(dispatches[0]["state"], "completed");
}

#[tokio::test]
async fn every_injected_fault_stops_and_locks_the_bench() {
    let (plan, _) = scenario_plan(5);
    // The collision is injected half way through robot 12's own motion,
    // so that it happens while the robot moves whatever the plan's timing.
    let doc = PlanDocument::from_json(&plan).unwrap();
    let twelve = doc
        .plan
        .trajectory
        .robots
        .iter()
        .find(|r| r.robot == 12)
        .expect("robot 12 moves");
    let collide_at_s = 0.5 * twelve.end_s();
    let cases: Vec<(Faults, &str)> = vec![
        (
            Faults {
                silent: vec![7],
                ..Faults::default()
            },
            "robot 7 did not answer",
        ),
        (
            Faults {
                slow: vec![SlowReplies {
                    robot: 3,
                    delay_s: 2.0,
                }],
                ..Faults::default()
            },
            "robot 3 did not answer",
        ),
        (
            Faults {
                collision: Some(InjectedCollision {
                    robot: 12,
                    at_s: collide_at_s,
                }),
                ..Faults::default()
            },
            "collision reported by robot(s) [12]",
        ),
        (
            Faults {
                drop: vec![DroppedFrames {
                    robot: 5,
                    after: 8,
                    once: false,
                }],
                ..Faults::default()
            },
            "robot 5 did not answer",
        ),
    ];
    for (faults, want) in cases {
        let gw = start_with(|c| {
            c.sim_speed = 40.0;
            fast_timing(c);
            c.sim_faults = faults.clone();
        })
        .await;
        let mut viewer = gw.client("viewer").await;
        let (_operator, id) = if want.starts_with("robot 7") || want.starts_with("robot 3") {
            // A robot that does not answer at start-up locks the bench
            // before any plan: nothing may be dispatched.
            let mut operator = gw.client("operator").await;
            let mut approver = gw.client("approver").await;
            let id = operator.request(submit(&plan, "")).await.unwrap().unwrap();
            approver.request(approve(&plan, id)).await.unwrap();
            let why = operator.request(dispatch(&plan, id)).await.unwrap_err();
            assert!(
                why.contains("locked") && why.contains("did not answer at start-up"),
                "{why}"
            );
            // Cleared by hand (the robot is back), the dispatch fails on it.
            let mut c = gw.client("operator").await;
            let why = c
                .request(ClientMessage::Unlock {
                    reason: "power-cycled".into(),
                })
                .await
                .unwrap_err();
            assert!(why.contains("do not answer"), "{why}");
            continue;
        } else {
            dispatched(&gw, &plan).await
        };
        let end = final_state(&mut viewer).await;
        assert_eq!(end.state, DispatchState::Failed, "{want}");
        assert!(end.reason.contains(want), "{} (wanted {want})", end.reason);
        let (_, bench) = get(gw.addr, &viewer.cookie, "/api/bench").await;
        assert_eq!(bench["locked"], true);
        assert_eq!(bench["moving"], false);
        let (_, audit) = get(gw.addr, &viewer.cookie, &format!("/api/audit?plan={id}")).await;
        let last = audit.as_array().unwrap().last().unwrap().clone();
        assert_eq!(last["action"], "dispatch_failed");
        assert!(last["detail"].as_str().unwrap().contains(want), "{last}");
        if want.starts_with("collision") {
            // Locked until the flags are cleared, and then unlocked, by people.
            let mut op = gw.client("operator").await;
            let unlock = ClientMessage::Unlock {
                reason: "looked".into(),
            };
            let why = op.request(unlock.clone()).await.unwrap_err();
            assert!(
                why.contains("robots [12] still report a collision"),
                "{why}"
            );
            op.request(ClientMessage::ClearCollisions {
                reason: "robot 12 checked".into(),
            })
            .await
            .unwrap();
            op.request(unlock).await.unwrap();
        }
    }
}

#[tokio::test]
async fn a_stop_in_mid_motion_halts_every_robot() {
    let gw = start_with(|c| c.sim_speed = 5.0).await;
    let (plan, _) = scenario_plan(5);
    let (mut operator, _) = dispatched(&gw, &plan).await;
    operator
        .wait_for(|m| matches!(m, ServerMessage::Telemetry { bench } if bench.moving))
        .await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    operator.request(ClientMessage::Stop).await.unwrap();
    let end = final_state(&mut operator).await;
    assert_eq!(end.state, DispatchState::Stopped);
    let (_, first) = get(gw.addr, &operator.cookie, "/api/bench").await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    let (_, later) = get(gw.addr, &operator.cookie, "/api/bench").await;
    assert_eq!(
        first["positions"], later["positions"],
        "nothing moves after the stop"
    );
    assert_eq!(later["locked"], true);
    // The bench's own robots agree: none is moving.
    let moved: Vec<_> = first["positions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["beta"].as_f64().unwrap() < 179.9 || p["alpha"].as_f64().unwrap() > 0.1)
        .collect();
    assert!(!moved.is_empty(), "some robots had started moving");
}

#[test]
fn encode_prints_the_exact_frames_and_a_missing_interface_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("moves.json");
    std::fs::write(
        &traj,
        r#"{"5": {"alpha": [[0, 0], [90, 1.5]], "beta": [[180, 0]]}}"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_csa-gateway"))
        .arg("encode")
        .arg(&traj)
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 10);
    assert_eq!(lines[0], "(0.000000) can0 00140C10#");
    assert_eq!(lines[4], "(0.000640) can0 00142810#0200000001000000");
    // On the bus's grid 1.5 s becomes 1.5 x 1.0251 = 1.53765 s = 3075 ticks.
    assert_eq!(lines[6], "(0.000960) can0 00142C10#00000010030C0000");
    assert_eq!(lines[9], "(0.001440) can0 00003800#");
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"5000": {"alpha": [[0, 0]], "beta": [[180, 0]]}}"#).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_csa-gateway"))
        .arg("encode")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("robot 5000 cannot be addressed"));

    let console = dist();
    let out = Command::new(env!("CARGO_BIN_EXE_csa-gateway"))
        .args([
            "--bus",
            "socketcan:csanone0",
            "--bind",
            "127.0.0.1:0",
            "--dist",
        ])
        .arg(console.path())
        .arg("--data-dir")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot open CAN interface csanone0"), "{err}");
}
