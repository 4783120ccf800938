#!/usr/bin/env bash
# The README's picture of `smiarc top`: a real capture of the monitor watching the paper
# scenario (10 kHz, real time), rendered to docs/img/top.png. Needs tmux and Pillow.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/smiarc
prefix="shot$$"
out=$(mktemp -d)
$bin run --duration 20 --prefix "$prefix" --trace-every 0 --quiet --out "$out/run" >/dev/null 2>&1 &
run=$!
sleep 8
tmux new-session -d -s "$prefix" -x 132 -y 38 "$bin top --prefix $prefix"
sleep 4
tmux capture-pane -t "$prefix" -e -p > "$out/capture.txt"
tmux send-keys -t "$prefix" q
wait $run || true
python3 scripts/ansi-to-png.py "$out/capture.txt" docs/img/top.png
rm -rf "$out"
echo "docs/img/top.png"
