//! Target assignment, conflict repair included, on hex planes of 500 to
//! 20,000 robots with twice as many targets, one thread.
//!
//! `cargo bench -p csa-core --bench assignment`

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use criterion::{BenchmarkId, Criterion, SamplingMode};
    use csa_core::scenario::plane_radius_mm;
    use csa_core::{
        AssignmentOptions, Configuration, Distribution, FocalPlane, Layout, RobotGeometry, Target,
        assign,
    };
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn setup(robots: usize, targets: usize) -> (FocalPlane, Configuration, Vec<Target>) {
        let plane = FocalPlane::new(&Layout::hex(robots, 22.4), RobotGeometry::paper_bench());
        let start = Configuration::folded(plane.len());
        let d = Distribution::Uniform {
            r_max_mm: plane_radius_mm(&plane) + 11.2,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let targets = (0..targets)
            .map(|k| Target::at(k as u64, d.sample(&mut rng)))
            .collect();
        (plane, start, targets)
    }

    pub fn assignment(c: &mut Criterion) {
        let mut group = c.benchmark_group("assign-optimal");
        group.sampling_mode(SamplingMode::Flat);
        for (robots, targets) in [
            (500, 1000),
            (5000, 5000),
            (5000, 10_000),
            (20_000, 20_000),
            (20_000, 40_000),
        ] {
            let (plane, start, t) = setup(robots, targets);
            if robots >= 5000 {
                group.sample_size(10);
            }
            let options = AssignmentOptions::default();
            group.bench_with_input(
                BenchmarkId::new(format!("{robots}-robots"), targets),
                &t,
                |b, t| b.iter(|| assign(&plane, &start, t, &options).unwrap()),
            );
        }
        group.finish();
    }
}

#[cfg(not(target_arch = "wasm32"))]
criterion::criterion_group!(benches, native::assignment);
#[cfg(not(target_arch = "wasm32"))]
criterion::criterion_main!(benches);

#[cfg(target_arch = "wasm32")]
fn main() {}
