//! A fixed number of the stack's iceoryx2 port calls, for `valgrind --tool=callgrind`
//! (instruction counts per call, independent of the machine's load):
//!
//! ```sh
//! cargo build --release -p smiarc-bench --example ports_profile
//! valgrind --tool=callgrind target/release/examples/ports_profile 100000 pair
//! ```
//!
//! `pair`: N × (`ports::send` of a `PlantSample` to one subscriber + `ports::recv`);
//! `empty`: N polls of the empty subscriber. The cost of one call is the difference of
//! two runs with different N, divided by the difference of N (the set-up cancels).
//! A third argument sets iceoryx2's `subscriber_expired_connection_buffer` (default 128).

use smiarc_bench::pingpong::stack_sizing;
use smiarc_contract::messages::{Header, PlantSample};
use smiarc_ipc::domain::remove_leftovers;
use smiarc_ipc::ports::{open_pubsub, publisher, recv, send, subscriber};

fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let mode = std::env::args().nth(2).unwrap_or_else(|| "pair".into());
    let (pairs, polls) = if mode == "empty" { (0, n) } else { (n, 0) };
    let expired: Option<usize> = std::env::args().nth(3).and_then(|a| a.parse().ok());
    let prefix = format!("benchprof{}", std::process::id());
    let mut got = 0u64;
    {
        let d = smiarc_bench::pingpong::open_domain(&prefix, "prof", expired).expect("iceoryx2 domain");
        let s = stack_sizing();
        let f = open_pubsub::<PlantSample>(&d, &format!("{prefix}/sample"), s.stream, 0).expect("service");
        let p = publisher(&f).expect("publisher");
        let sub = subscriber(&f, s.stream).expect("subscriber");
        for k in 0..pairs {
            let smp = PlantSample {
                header: Header { seq: k + 1, stamp_ns: k, run_id: 1 },
                k,
                t: 0.0,
                xbar: [0.0; 4],
                u_applied: 0.0,
                order: 2,
                status: 0,
            };
            send(&p, smp);
            if let Ok(Some(x)) = recv(&sub) {
                got += x.k & 1;
            }
        }
        for _ in 0..polls {
            if let Ok(Some(_)) = recv(&sub) {
                got += 1;
            }
        }
    }
    let _ = remove_leftovers(&prefix);
    println!("{got}");
}
