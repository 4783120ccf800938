"""ctypes mirrors of smiarc's #[repr(C)] messages (contract/src/messages.rs and
contract/src/health.rs), with the same type names, so iceoryx2's Python package opens the
stack's services with the types the Rust processes registered.

Keep in step with the Rust structs: tests/python.rs checks every size against Rust's.
"""

import ctypes

MAX_ORDER = 4
MAX_PARAMS = 32
HEALTH_ROLES = 3
NAME_BYTES = 16


class _Named(ctypes.Structure):
    """A structure whose iceoryx2 type name is `smiarc::<class name>`."""

    @classmethod
    def type_name(cls) -> str:
        return "smiarc::" + cls.__name__


class Header(_Named):
    _fields_ = [("seq", ctypes.c_uint64), ("stamp_ns", ctypes.c_uint64), ("run_id", ctypes.c_uint64)]


F = ctypes.c_double * MAX_PARAMS


class Telemetry(_Named):
    """controller → launcher: what one control step did (SI units)."""

    _fields_ = [
        ("header", Header),
        ("sample_k", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("xbar", ctypes.c_double * MAX_ORDER),
        ("x_d", ctypes.c_double),
        ("e", ctypes.c_double),
        ("s", ctypes.c_double),
        ("u", ctypes.c_double),
        ("u_unsat", ctypes.c_double),
        ("h", ctypes.c_double),
        ("u_applied", ctypes.c_double),
        ("compute_ns", ctypes.c_uint64),
        ("sample_stamp_ns", ctypes.c_uint64),
        ("order", ctypes.c_uint32),
        ("p", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("plant_status", ctypes.c_uint32),
        ("theta_hat", F),
        ("rho_l", F),
        ("rho_u", F),
        ("beta_l", F),
        ("beta_u", F),
        ("samples_lost", ctypes.c_uint64),
    ]


class Bounds(_Named):
    """identifier → controller: the SMI bounds β at SMI step k."""

    _fields_ = [
        ("header", Header),
        ("smi_k", ctypes.c_uint64),
        ("sample_k", ctypes.c_uint64),
        ("p", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("evidence", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("beta_l", F),
        ("beta_u", F),
        ("theta_c", F),
        ("diag_p", F),
        ("updates", ctypes.c_uint64),
        ("skipped", ctypes.c_uint64),
        ("divergences", ctypes.c_uint64),
        ("resets", ctypes.c_uint64),
        ("samples_lost", ctypes.c_uint64),
        ("residual_true", ctypes.c_double),
    ]


class RoleHealth(_Named):
    _fields_ = [("role", ctypes.c_uint32), ("state", ctypes.c_uint32), ("pid", ctypes.c_uint64), ("silent_ns", ctypes.c_uint64)]


class LatencyWindow(_Named):
    _fields_ = [(n, ctypes.c_uint64) for n in ("p50", "p90", "p99", "max", "count")]


class StackHealth(_Named):
    """launcher → monitors, ~10 Hz: reading it adds nothing to the control loop."""

    _fields_ = [
        ("header", Header),
        ("t", ctypes.c_double),
        ("duration_s", ctypes.c_double),
        ("control_period_s", ctypes.c_double),
        ("rate_hz", ctypes.c_double),
        ("sample_k", ctypes.c_uint64),
        ("steps", ctypes.c_uint64),
        ("mode", ctypes.c_uint32),
        ("p", ctypes.c_uint32),
        ("roles", RoleHealth * HEALTH_ROLES),
        ("late_periods", ctypes.c_uint64),
        ("periods_on_horizon", ctypes.c_uint64),
        ("safe_stops", ctypes.c_uint64),
        ("periods_in_safe_stop", ctypes.c_uint64),
        ("samples_lost", ctypes.c_uint64),
        ("bounds_received", ctypes.c_uint64),
        ("obe_updates", ctypes.c_uint64),
        ("obe_divergences", ctypes.c_uint64),
        ("round_trip", LatencyWindow),
        ("compute", LatencyWindow),
        ("e_abs_max", ctypes.c_double),
        ("u_last", ctypes.c_double),
        ("u_max", ctypes.c_double),
        ("theta_hat", F),
        ("rho_l", F),
        ("rho_u", F),
        ("beta_l", F),
        ("beta_u", F),
        ("rho_l0", F),
        ("rho_u0", F),
        ("theta_true", F),
        ("names", (ctypes.c_uint8 * NAME_BYTES) * MAX_PARAMS),
        ("units", (ctypes.c_uint8 * NAME_BYTES) * MAX_PARAMS),
    ]


SIZES = {c.__name__: ctypes.sizeof(c) for c in (Header, Telemetry, Bounds, RoleHealth, LatencyWindow, StackHealth)}

if __name__ == "__main__":
    for name, size in SIZES.items():
        print(name, size)
