#!/usr/bin/env python3
"""Controller stalls injected with SIGSTOP/SIGCONT into a real `smiarc run`.

For each stall length (default 0.5, 2, 5 and 20 ms, every 0.25 s) and each horizon setting
(the scenario's horizon, and `controller.horizon_s=0`: hold only), runs the paper scenario
for `--duration` s in real time, stops the controller process for the stall length every
`--every` s (from 1 s into the run), and prints a markdown table of max |e| over the last
2 s, safe stops, periods run on the horizon / held, and the longest open-loop stretch.
Also one run without stalls per setting, the baseline.

    python3 scripts/stall-table.py [--smiarc target/release/smiarc] [--duration 10]

It only reads the runs' summary.json; the run folders are left in --out (default /tmp).
"""
import argparse, json, os, signal, subprocess, sys, time


def pids_of(prefix, sub):
    out = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
        except OSError:
            continue
        if len(cmd) > 1 and cmd[1] == sub.encode() and prefix.encode() in cmd:
            out.append(int(pid))
    return out


def precise_sleep(s):
    end = time.monotonic() + s
    if s > 0.002:
        time.sleep(s - 0.001)
    while time.monotonic() < end:
        pass


def realtime_injector():
    """The injector runs at SCHED_FIFO 80 on the controller's core (the last one): at the
    default scheduler its SIGCONT waits behind other tasks for tens of ms, and the stall is
    longer than asked. While the controller is stopped its core is free."""
    os.sched_setaffinity(0, {os.cpu_count() - 1})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
    except PermissionError:
        print("warning: SCHED_FIFO not permitted; stalls may be longer than asked", file=sys.stderr)


def run(args, tag, stall_s, sets):
    prefix = f"stall{os.getpid()}{tag}"
    out = os.path.join(args.out, f"stall-{tag}")
    cmd = [args.smiarc, "run", "--duration", str(args.duration), "--prefix", prefix, "--out", out, "--json", "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    stalls = 0
    longest = 0.0
    if stall_s > 0:
        t0 = time.monotonic()
        while not pids_of(prefix, "controller") and time.monotonic() - t0 < 20:
            time.sleep(0.01)
        pids = pids_of(prefix, "controller")
        time.sleep(1.0)
        start = time.monotonic()
        while p.poll() is None and time.monotonic() - start < args.duration - 1.5:
            t_stop = time.monotonic()
            for pid in pids:
                os.kill(pid, signal.SIGSTOP)
            precise_sleep(stall_s)
            for pid in pids:
                os.kill(pid, signal.SIGCONT)
            longest = max(longest, time.monotonic() - t_stop)
            stalls += 1
            time.sleep(max(0.0, args.every - stall_s))
    stdout, _ = p.communicate(timeout=args.duration * 3 + 60)
    try:
        s = json.loads(stdout)
    except ValueError:
        return {"error": "no summary", "stalls": stalls}
    s["stalls"] = stalls
    s["longest_injected_ms"] = round(longest * 1e3, 2)
    return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--smiarc", default="target/release/smiarc")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--every", type=float, default=0.25)
    ap.add_argument("--stalls-ms", default="0,0.5,2,5,20")
    ap.add_argument("--out", default="/tmp")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare-predictors", action="store_true",
                    help="compare the horizon's predictors (desired, model) instead of horizon vs hold only")
    args = ap.parse_args()
    settings = [("horizon", []), ("hold only", ["controller.horizon_s=0"])]
    if args.compare_predictors:
        settings = [("desired", []), ("model", ['controller.horizon_predictor="model"'])]
    realtime_injector()
    rows = []
    for ms in [float(x) for x in args.stalls_ms.split(",")]:
        for name, sets in settings:
            tag = f"{ms:g}ms-{name.replace(' ', '')}".replace(".", "p")
            s = run(args, tag, ms / 1000.0, sets)
            rows.append((ms, name, s))
            print(f"{ms:g} ms, {name}: max|e| last 2 s = {s.get('max_abs_error_last2s')}, "
                  f"safe stops {s.get('safe_stops')}, stalls {s.get('stalls')}", file=sys.stderr)
    if args.json:
        print(json.dumps([{"stall_ms": m, "setting": n, "summary": s} for m, n, s in rows]))
        return
    print("| stall | setting | stalls (longest, ms) | max \\|e\\| last 2 s | safe stops | periods on horizon | periods held | longest open loop | late periods |")
    print("|---|---|---|---|---|---|---|---|---|")
    for ms, name, s in rows:
        e = s.get("max_abs_error_last2s")
        print(f"| {ms:g} ms | {name} | {s.get('stalls')} ({s.get('longest_injected_ms')}) | {e:.2e} m | {s.get('safe_stops')} | {s.get('periods_on_horizon')} | "
              f"{s.get('periods_held')} | {s.get('longest_open_loop')} | {s.get('late_periods')} |" if e is not None else
              f"| {ms:g} ms | {name} | {s.get('stalls')} | — | {s.get('error')} | | | | |")


if __name__ == "__main__":
    main()
