//! The inner loop: segment distance, and the minimum clearance of a whole
//! configuration.
//!
//! `cargo bench -p csa-core --bench geometry`

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use criterion::{BenchmarkId, Criterion};
    use csa_core::collision::segment_distance;
    use csa_core::{
        Configuration, FocalPlane, Layout, RobotGeometry, Scenario, ScenarioSpec, Segment,
    };
    use glam::DVec2;
    use std::hint::black_box;

    pub fn geometry(c: &mut Criterion) {
        let s = Segment::new(DVec2::new(0.0, 0.0), DVec2::new(15.0, 3.0));
        let t = Segment::new(DVec2::new(20.0, -4.0), DVec2::new(9.0, 12.0));
        c.bench_function("segment_distance", |b| {
            b.iter(|| segment_distance(black_box(s), black_box(t)))
        });
        let mut group = c.benchmark_group("min_clearance");
        for n in [19, 500, 5000] {
            let plane = FocalPlane::new(&Layout::hex(n, 22.4), RobotGeometry::paper_bench());
            let config: Configuration =
                Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, 3))
                    .unwrap()
                    .start;
            group.bench_with_input(BenchmarkId::from_parameter(n), &config, |b, config| {
                b.iter(|| plane.min_clearance(config))
            });
        }
        group.finish();
    }
}

#[cfg(not(target_arch = "wasm32"))]
criterion::criterion_group!(benches, native::geometry);
#[cfg(not(target_arch = "wasm32"))]
criterion::criterion_main!(benches);

#[cfg(target_arch = "wasm32")]
fn main() {}
