#!/usr/bin/env bash
# Host-stall emulator for testing under a host far noisier than the one the tests are
# written for: every 1–4 s it stops one random smiarc process (plant, controller,
# identifier, bridges, emulators, launcher, suite) with SIGSTOP for 20–150 ms, then
# continues it. The host the project targets loses ~3 % of each core in gaps of 50 µs to
# several ms; CI has seen a process held ~120 ms. Run it beside `cargo test --workspace
# --no-fail-fast`: a test that fails under it either found a defect or asserts what a
# stalled host cannot give (then it must tell the stall apart, report it and run again).
#
#   scripts/stall-inject.sh [SECONDS=1800] [LOG=stall-inject.log]
set -u
end=$(( $(date +%s) + ${1:-1800} ))
log=${2:-stall-inject.log}
: > "$log"
roles='plant-sim|controller|identifier|drive-bridge|drive-emu|ecat-bridge|ecat-emu|zenoh-bridge|remote|run|conformance|top'
while [ "$(date +%s)" -lt "$end" ]; do
  sleep "$(awk -v r="$RANDOM" 'BEGIN { printf "%.3f", 1 + 3 * r / 32767 }')"
  mapfile -t pids < <(pgrep -f "smiarc ($roles)( |$)")
  [ ${#pids[@]} -eq 0 ] && continue
  p=${pids[$((RANDOM % ${#pids[@]}))]}
  # a process a test stopped on purpose (a frozen plant) is left alone: continuing it
  # would undo the test's fault
  state=$(awk '{ print $3 }' "/proc/$p/stat" 2>/dev/null) || continue
  [ "$state" = T ] && continue
  ms=$(( 20 + RANDOM % 131 ))
  cmd=$(tr '\0' ' ' < "/proc/$p/cmdline" 2>/dev/null | cut -c1-100)
  kill -STOP "$p" 2>/dev/null || continue
  sleep "$(printf '0.%03d' "$ms")"
  kill -CONT "$p" 2>/dev/null
  echo "$(date +%T.%3N) stopped ${ms} ms: $p $cmd" >> "$log"
done
