#!/usr/bin/env bash
# Regenerates the README's pictures in docs/img/ from real runs (nothing is drawn by hand):
#   fig1.png, fig2.png       `smiarc simulate` of the paper scenario (20 s, 10 kHz)
#   compare-overlay.png      `smiarc compare` of the paper scenario (|e|(t) of the four controllers)
#   latency.png              a 5 s `smiarc run` of the paper scenario on the three-process stack
# Usage: scripts/readme-images.sh   (from anywhere; takes about a minute)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/smiarc
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$bin" simulate --quiet --out "$tmp/sim" > "$tmp/sim.txt"
# every 2nd period in the traces is plenty for the overlay (the table uses every period)
"$bin" compare --quiet --trace-every 2 --out "$tmp/compare" > "$tmp/compare.txt"
"$bin" run --quiet --duration 5 --out "$tmp/stack" --json > "$tmp/stack.json"

mkdir -p docs/img
cp "$tmp/sim/fig1.png" docs/img/fig1.png
cp "$tmp/sim/fig2.png" docs/img/fig2.png
cp "$tmp/compare/overlay.png" docs/img/compare-overlay.png
cp "$tmp/stack/latency.png" docs/img/latency.png
cat "$tmp/compare.txt"
# how healthy the stack run was (the latency plot is only as good as the machine)
grep -oE '"(samples_published|samples_lost|telemetry_lost|deadline_misses|safe_stops)":[0-9]+' "$tmp/stack.json" | tr '\n' ' '
echo
ls -l docs/img
