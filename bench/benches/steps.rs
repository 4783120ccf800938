//! Step costs for p = 4, 8, 16, 32 parameters (issue 4, item 2):
//!
//! ```sh
//! cargo bench -p smiarc-bench --bench steps
//! cargo run --release -p smiarc-bench --bin steps-table     # the table from criterion's estimates
//! ```
//!
//! * `obe_update_bounds/p`: one iteration = [`OBE_BATCH`] (16) `Obe::update` calls, each
//!   followed by `ellipsoid_bounds::coordinate_bounds`, replayed from the same warmed-up
//!   ellipsoid (copied outside the timing); each datum updates (ω > 0), and the batch
//!   carries the one full positive-definiteness test the identifier runs every 16 updates;
//! * `controller_step/p`: `ControllerCore::step` (smi-arc);
//! * `filter_push/p`: `FilterBank::push`;
//! * `plant_rk4_step/p`: `ClassOnePlant::step` (one period h, 4 RK4 sub-steps).

use criterion::{black_box, criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use smiarc_bench::fixtures::{ControllerFixture, FilterFixture, ObeFixture, PlantFixture, OBE_BATCH, PS};
use std::time::Duration;

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("obe_update_bounds");
    g.throughput(Throughput::Elements(OBE_BATCH as u64));
    for p in PS {
        let mut f = ObeFixture::new(p);
        let start = f.start.clone();
        g.bench_with_input(BenchmarkId::from_parameter(p), &p, |b, _| {
            b.iter_batched_ref(|| start.clone(), |o| black_box(f.run(o)), BatchSize::SmallInput)
        });
    }
    g.finish();

    let mut g = c.benchmark_group("controller_step");
    for p in PS {
        let mut f = ControllerFixture::new(p);
        g.bench_with_input(BenchmarkId::from_parameter(p), &p, |b, _| b.iter(|| black_box(f.step())));
    }
    g.finish();

    let mut g = c.benchmark_group("filter_push");
    for p in PS {
        let mut f = FilterFixture::new(p);
        g.bench_with_input(BenchmarkId::from_parameter(p), &p, |b, _| b.iter(|| black_box(f.step())));
    }
    g.finish();

    let mut g = c.benchmark_group("plant_rk4_step");
    for p in PS {
        let mut f = PlantFixture::new(p);
        g.bench_with_input(BenchmarkId::from_parameter(p), &p, |b, _| b.iter(|| black_box(f.step())));
    }
    g.finish();
}

criterion_group! {
    name = benches;
    // 16 benchmarks on a shared 2-core machine: about 1 minute in all
    config = Criterion::default().warm_up_time(Duration::from_millis(700)).measurement_time(Duration::from_secs(3)).sample_size(50);
    targets = steps
}
criterion_main!(benches);
