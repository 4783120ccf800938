//! Benchmarks for smiarc (see docs/performance.md once written).
