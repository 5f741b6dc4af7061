use csa_core::assignment::{AssignmentOptions, assign};
use csa_core::focal_plane::FocalPlane;
use csa_core::planner::{CapfParams, Coordination, plan};
use csa_core::scenario::{Scenario, ScenarioSpec};
use std::time::Instant;

fn main() {
    let n: u64 = std::env::var("N")
        .map(|v| v.parse().unwrap())
        .unwrap_or(100);
    let robots: usize = std::env::var("R").map(|v| v.parse().unwrap()).unwrap_or(19);
    let plane = if robots == 19 {
        FocalPlane::bench19()
    } else {
        FocalPlane::new(
            &csa_core::layout::Layout::hex(robots, 22.4),
            csa_core::robot::RobotGeometry::paper_bench(),
        )
    };
    let params = CapfParams::default();
    for coordination in [Coordination::Direct, Coordination::TwoPhase] {
        let (mut complete, mut field_only, mut bad, mut arrived) = (0, 0, 0, 0);
        let (mut ratio, mut waves) = (0.0, 0);
        let clock = Instant::now();
        for seed in 0..n {
            let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
            let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
            let targets = a.final_configuration();
            let p = plan(&plane, &s.start, &targets, coordination, &params).unwrap();
            arrived += p.outcome.arrived;
            complete += p.outcome.complete as usize;
            field_only += (p.outcome.complete && p.outcome.fallback_waves == 0) as usize;
            waves += p.outcome.fallback_waves;
            bad += (!p.verification.ok) as usize;
            if p.outcome.complete {
                ratio += p.outcome.coordination_time_s / p.outcome.lower_bound_s.max(1e-9);
            }
            if !p.outcome.complete && std::env::var("V").is_ok() {
                for r in &p.outcome.robots {
                    if let Some(why) = &r.reason {
                        println!("seed {seed} robot {}: {why}", r.robot);
                    }
                }
            }
            if !p.verification.ok {
                println!("seed {seed}: {:?}", &p.verification.violations[..1]);
                if let csa_core::verify::Violation::Speed { robot, t_s, .. } =
                    p.verification.violations[0]
                {
                    let r = p
                        .trajectory
                        .robots
                        .iter()
                        .find(|r| r.robot == robot)
                        .unwrap();
                    let k = r.alpha.points.partition_point(|q| q.0 < t_s - 1e-9);
                    println!(
                        "  {:?}",
                        &r.alpha.points[k.saturating_sub(2)..(k + 3).min(r.alpha.points.len())]
                    );
                }
            }
        }
        println!(
            "{coordination:?}: complete {complete}/{n} (field alone {field_only}), robots {arrived}/{}, waves {waves}, unsafe {bad}, mean time/bound {:.2}, {:.1} ms/plan",
            n as usize * plane.len(),
            ratio / complete.max(1) as f64,
            clock.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    }
}
