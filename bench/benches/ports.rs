//! The CPU cost of the stack's iceoryx2 port calls, in one thread (no second core, no
//! cache line crossing): what a message costs before the transfer between cores.
//!
//! ```sh
//! cargo bench -p smiarc-bench --bench ports
//! ```
//!
//! * `iox/loan_send_receive`: `smiarc_ipc::ports::send` (loan, write, send) of a
//!   `PlantSample` to one subscriber, then `recv` (receive, copy out, release);
//! * `iox/send_copy_receive`: the same with `publisher.send_copy`;
//! * `iox/receive_empty`: one poll of an empty subscriber (what a spinning side repeats);
//! * `iox/loan_send_receive_2sub`: two subscribers on the service (as the plant's samples
//!   have: controller and identifier), both receiving.
//!
//! Services with the stack's sizes (the paper scenario), in an isolated domain.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use smiarc_bench::pingpong::stack_sizing;
use smiarc_contract::messages::{Header, PlantSample};
use smiarc_ipc::domain::{remove_leftovers, Domain};
use smiarc_ipc::ports::{open_pubsub, publisher, recv, send, subscriber};
use std::time::Duration;

fn sample(k: u64) -> PlantSample {
    PlantSample {
        header: Header { seq: k + 1, stamp_ns: k, run_id: 1 },
        k,
        t: 0.0,
        xbar: [0.0; 4],
        u_applied: 0.0,
        order: 2,
        status: 0,
    }
}

fn ports(c: &mut Criterion) {
    let prefix = format!("benchports{}", std::process::id());
    {
        let d = Domain::open(&prefix, "bench").expect("iceoryx2 domain");
        let s = stack_sizing();
        let f = open_pubsub::<PlantSample>(&d, &format!("{prefix}/sample"), s.stream, 0).expect("service");
        let p = publisher(&f).expect("publisher");
        let sub = subscriber(&f, s.stream).expect("subscriber");
        let mut g = c.benchmark_group("iox");
        let mut k = 0u64;
        g.bench_function("loan_send_receive", |b| {
            b.iter(|| {
                k += 1;
                send(&p, sample(k));
                black_box(recv(&sub).ok().flatten())
            })
        });
        g.bench_function("send_copy_receive", |b| {
            b.iter(|| {
                k += 1;
                let _ = p.send_copy(sample(k));
                black_box(recv(&sub).ok().flatten())
            })
        });
        g.bench_function("receive_empty", |b| b.iter(|| black_box(recv(&sub).ok().flatten())));
        let sub2 = subscriber(&f, s.stream).expect("second subscriber");
        g.bench_function("loan_send_receive_2sub", |b| {
            b.iter(|| {
                k += 1;
                send(&p, sample(k));
                black_box(recv(&sub2).ok().flatten());
                black_box(recv(&sub).ok().flatten())
            })
        });
        g.finish();
    }
    let _ = remove_leftovers(&prefix);
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(700)).measurement_time(Duration::from_secs(3)).sample_size(50);
    targets = ports
}
criterion_main!(benches);
