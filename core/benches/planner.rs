//! Planning and verification of a seeded scenario (previous-observation
//! start, optimal assignment, direct coordination), one thread: the 19-robot
//! bench and a 100-robot hex plane. Larger planes take minutes a plan and
//! are measured one run at a time, stage by stage, with `csa bench`.
//!
//! `cargo bench -p csa-core --bench planner`

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use criterion::{BenchmarkId, Criterion, SamplingMode};
    use csa_core::{
        AssignmentOptions, CapfParams, Configuration, Coordination, FocalPlane, Layout,
        RobotGeometry, Scenario, ScenarioSpec, assign, plan,
    };

    fn setup(robots: usize, seed: u64) -> (FocalPlane, Configuration, Configuration) {
        let plane = FocalPlane::new(&Layout::hex(robots, 22.4), RobotGeometry::paper_bench());
        let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
        let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
        (plane, s.start, a.final_configuration())
    }

    pub fn planner(c: &mut Criterion) {
        let mut group = c.benchmark_group("plan-and-verify");
        group.sampling_mode(SamplingMode::Flat);
        group.sample_size(10);
        let params = CapfParams::default();
        for robots in [19, 100] {
            let (plane, start, targets) = setup(robots, 1);
            group.bench_with_input(BenchmarkId::new("direct", robots), &robots, |b, _| {
                b.iter(|| plan(&plane, &start, &targets, Coordination::Direct, &params).unwrap())
            });
        }
        group.finish();
    }
}

#[cfg(not(target_arch = "wasm32"))]
criterion::criterion_group!(benches, native::planner);
#[cfg(not(target_arch = "wasm32"))]
criterion::criterion_main!(benches);

#[cfg(target_arch = "wasm32")]
fn main() {}
