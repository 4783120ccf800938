#!/usr/bin/env python3
"""Reads a run's run.mcap with the `mcap` package from PyPI (an independent reader) and
checks it against the run's trace.csv and summary.json.

    python3 check_mcap.py RUN_DIR simulate|run

Checks: the channel list, each channel's schema (name, encoding, field names), the message
count per channel, that log times are the messages' plant times, and that every sample and
command (and the telemetry's trace columns) equals trace.csv row by row, bit for bit.
Exits non-zero with a message on the first failure."""

import csv
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

# what smiarc records, written out independently of the Rust tables
FIELDS = {
    "smiarc.PlantSample": ["seq", "stamp_ns", "run_id", "k", "t", "xbar", "u_applied", "order", "status"],
    "smiarc.Command": ["seq", "stamp_ns", "run_id", "sample_k", "u", "status"],
    "smiarc.Telemetry": ["seq", "stamp_ns", "run_id", "sample_k", "t", "xbar", "x_d", "e", "s", "u", "u_unsat",
                         "h", "u_applied", "compute_ns", "order", "p", "flags", "plant_status", "theta_hat",
                         "rho_l", "rho_u", "beta_l", "beta_u", "sample_stamp_ns", "samples_lost"],
    "smiarc.Bounds": ["seq", "stamp_ns", "run_id", "smi_k", "sample_k", "p", "status", "beta_l", "beta_u",
                      "theta_c", "diag_p", "updates", "skipped", "divergences", "resets", "samples_lost",
                      "residual_true", "evidence"],
    "smiarc.ProcessStatus": ["seq", "stamp_ns", "run_id", "role", "state", "detail", "pid"],
    "smiarc.Event": ["t", "text"],
}
TOPICS = {
    "/plant/sample": "smiarc.PlantSample",
    "/controller/command": "smiarc.Command",
    "/controller/telemetry": "smiarc.Telemetry",
    "/identifier/bounds": "smiarc.Bounds",
    "/process/status": "smiarc.ProcessStatus",
    "/events": "smiarc.Event",
}


def fail(msg):
    print(f"check_mcap: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def main():
    run_dir, kind = sys.argv[1], sys.argv[2]
    summary = json.load(open(f"{run_dir}/summary.json"))
    with open(f"{run_dir}/trace.csv") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], [[float(x) for x in r] for r in rows[1:]]
    col = {n: i for i, n in enumerate(header)}
    names = summary["parameter_names"]
    check(len(rows) == summary["trace_rows"], f"trace.csv has {len(rows)} rows, summary says {summary['trace_rows']}")

    with open(f"{run_dir}/run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        s = reader.get_summary()
        check(s is not None, "no summary section")
        topics = {c.topic: c for c in s.channels.values()}
        want = set(TOPICS) - ({"/process/status"} if kind == "simulate" else set())
        check(set(topics) == want, f"channels {sorted(topics)}, expected {sorted(want)}")
        for topic, c in topics.items():
            sch = s.schemas[c.schema_id]
            check(sch.name == TOPICS[topic], f"{topic}: schema {sch.name}")
            check(sch.encoding == "protobuf" and c.message_encoding == "protobuf", f"{topic}: encodings")
        counts = {c.topic: s.statistics.channel_message_counts.get(cid, 0) for cid, c in s.channels.items()}
        n = len(rows)
        for t in ["/plant/sample", "/controller/command", "/controller/telemetry"]:
            check(counts[t] == n, f"{t}: {counts[t]} messages, trace.csv has {n} rows")
        smi = summary["obe_updates"] + summary["obe_skipped"] + summary["obe_divergences"] + summary["obe_resets"]
        check(counts["/identifier/bounds"] >= smi > 0, f"bounds: {counts['/identifier/bounds']} messages, {smi} SMI steps")
        check(counts["/events"] >= 1, "no events")
        if kind == "run":
            check(counts["/process/status"] >= 3, f"status: {counts['/process/status']} messages")

        seen = {t: 0 for t in topics}
        fields_checked = set()
        for schema, channel, message, m in reader.iter_decoded_messages():
            t = channel.topic
            if schema.name not in fields_checked:
                got = [f.name for f in m.DESCRIPTOR.fields]
                check(got == FIELDS[schema.name], f"{schema.name} fields {got}")
                fields_checked.add(schema.name)
            i = seen[t]
            seen[t] += 1
            if t == "/plant/sample":
                r = rows[i]
                check(m.t == r[col["t"]] and list(m.xbar) == [r[col["x"]], r[col["xdot"]]]
                      and m.u_applied == r[col["u_applied"]], f"sample {i} differs from trace.csv row {i}: {m}")
                check(message.log_time == round(m.t * 1e9), f"sample {i}: log time {message.log_time}, t {m.t}")
                check(i == 0 or m.k > prev_k, f"sample {i}: k not increasing")
                prev_k = m.k
            elif t == "/controller/command":
                check(m.u == rows[i][col["u"]], f"command {i}: u {m.u} != trace.csv {rows[i][col['u']]}")
            elif t == "/controller/telemetry":
                r = rows[i]
                check(m.e == r[col["e"]] and m.x_d == r[col["x_d"]], f"telemetry {i}: e/x_d differ")
                for g in ["theta_hat", "rho_l", "rho_u", "beta_l", "beta_u"]:
                    want = [r[col[f"{g}_{p}"]] for p in names]
                    got = list(getattr(m, g))
                    same = all(a == b or (a != a and b != b) for a, b in zip(got, want)) and len(got) == len(want)
                    check(same, f"telemetry {i}: {g} {got} != {want}")
        for t in ["/plant/sample", "/controller/command", "/controller/telemetry"]:
            check(seen[t] == n, f"{t}: decoded {seen[t]} messages")
    print(f"check_mcap: ok: {kind}, {n} rows, channels {sorted(topics)}, counts {counts}")


if __name__ == "__main__":
    main()
