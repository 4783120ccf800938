"""Subscribes to a running smiarc stack's telemetry and bounds with iceoryx2's Python
package and prints them; --plot draws |e|(t) with matplotlib at the end.

Requirements (examples/python/requirements.txt): python3, iceoryx2==0.10.0 (the
version of the Rust crate the stack is built with), and matplotlib for --plot only:

    python3 -m pip install -r examples/python/requirements.txt

A missing package is named on stderr (exit code 2) before anything is opened.

    smiarc run --duration 20 &          # a stack, prefix `smiarc`
    python3 examples/python/watch.py --prefix smiarc --seconds 5

Each smiarc prefix is an iceoryx2 domain of its own: global prefix `smiarc_<prefix>_` and
root path /tmp/smiarc-iceoryx2/<prefix>/ (ipc/src/domain.rs); this script sets the same.
Subscribing to telemetry adds a subscriber to the controller's telemetry publisher (after
the command, off the loop's critical path); the launcher's `StackHealth` (~10 Hz) is the
zero-cost way to watch (--health).
"""

import argparse
import importlib
import math
import sys
import time

from smiarc_messages import Bounds, StackHealth, Telemetry

# (module, what to install, what needs it)
ICEORYX2 = ("iceoryx2", "iceoryx2==0.10.0", "watch.py")
MATPLOTLIB = ("matplotlib", "matplotlib", "watch.py --plot")

iox2 = None  # iceoryx2, imported by require() in main()


def require(module: str, package: str, who: str):
    """Imports `module`, or exits with code 2 and one line naming the package to install."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        sys.stderr.write(
            f"watch.py: error: {who} needs the Python package `{package}`, which cannot be imported ({e}); "
            f"install it with: python3 -m pip install '{package}' "
            f"(or all of examples/python/requirements.txt)\n"
        )
        sys.exit(2)


def node_for(prefix: str):
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(f"smiarc_{prefix}_")
    cfg.global_cfg.root_path = iox2.Path.new(f"/tmp/smiarc-iceoryx2/{prefix}/")
    return iox2.NodeBuilder.new().config(cfg).create(iox2.ServiceType.Ipc)


def subscriber(node, name: str, t):
    service = node.service_builder(iox2.ServiceName.new(name)).publish_subscribe(t).open()
    return service.subscriber_builder().create()


def receive_all(sub, t):
    out = []
    while True:
        s = sub.receive()
        if s is None:
            return out
        v = t.from_buffer_copy(s.payload().contents)
        s.delete()
        out.append(v)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prefix", default="smiarc")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--every", type=int, default=1000, help="print every N-th telemetry")
    ap.add_argument("--health", action="store_true", help="also print the launcher's health")
    ap.add_argument("--plot", metavar="PNG", help="draw |e|(t) into PNG (needs matplotlib)")
    a = ap.parse_args()

    global iox2
    iox2 = require(*ICEORYX2)
    if a.plot:
        require(*MATPLOTLIB)  # checked now, not after the whole watch
    node = node_for(a.prefix)
    tel = subscriber(node, f"{a.prefix}/controller/telemetry", Telemetry)
    bnd = subscriber(node, f"{a.prefix}/identifier/bounds", Bounds)
    hlt = subscriber(node, f"{a.prefix}/launcher/health", StackHealth) if a.health else None
    ts, es = [], []
    n_tel = n_bnd = 0
    until = time.monotonic() + a.seconds
    while time.monotonic() < until:
        for m in receive_all(tel, Telemetry):
            if not all(math.isfinite(v) for v in (m.t, m.e, m.u)):
                continue  # validated on receipt, as the Rust side does
            if n_tel % a.every == 0:
                print(f"telemetry k={m.sample_k} t={m.t:.4f} s e={m.e:+.3e} m u={m.u:+.3f} N theta_hat[0]={m.theta_hat[0]:.5f}")
            n_tel += 1
            ts.append(m.t)
            es.append(abs(m.e))
        for b in receive_all(bnd, Bounds):
            p = b.p
            beta = ", ".join(f"[{b.beta_l[i]:.4f}, {b.beta_u[i]:.4f}]" for i in range(p))
            print(f"bounds smi_k={b.smi_k} updates={b.updates} beta={beta}")
            n_bnd += 1
        if hlt is not None:
            for h in receive_all(hlt, StackHealth):
                print(f"health t={h.t:.2f} s rate={h.rate_hz:.0f} Hz late={h.late_periods} round-trip p99={h.round_trip.p99 / 1e3:.1f} us")
        time.sleep(0.005)
    print(f"received {n_tel} telemetry and {n_bnd} bounds messages in {a.seconds} s")
    if a.plot and ts:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        plt.semilogy(ts, es)
        plt.xlabel("t [s]")
        plt.ylabel("|e| [m]")
        plt.savefig(a.plot, dpi=100)
    return 0 if n_tel > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
