//! Benchmarks for smiarc (docs/performance.md):
//!
//! * the `latency` binary: control-loop round trips of the real stack against its
//!   transport's floor ([`pingpong`], [`stack`]), tables, JSON and a percentile plot
//!   ([`report`], [`plot`]), and the throughput of `simulate` and of a lock-step stack;
//! * `benches/steps.rs` (criterion): the cost of each algorithm step for p = 4 … 32
//!   ([`fixtures`]), tabulated by the `steps-table` binary.

pub mod error;
pub mod fixtures;
pub mod hist;
pub mod monitor;
pub mod pingpong;
pub mod report;
pub mod stack;
