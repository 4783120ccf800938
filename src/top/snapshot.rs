//! One health message as JSON (`smiarc top --once --json`): every field, in SI units, a
//! value that is not known is null.

use crate::verdict::round_ns;
use serde_json::{json, Value};
use smiarc_contract::health::{name_of, LatencyWindow, RoleHealth, StackHealth};
use smiarc_contract::messages::role;

/// The name of a process's last state: "unknown" if never heard of, "invalid" for a wire
/// value that names no state.
pub fn state_name(r: &RoleHealth) -> &'static str {
    match r.state() {
        Ok(Some(s)) => s.name(),
        Ok(None) => "unknown",
        Err(_) => "invalid",
    }
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn latency(w: &LatencyWindow) -> Value {
    let us = |ns: u64| if w.count == 0 { Value::Null } else { json!(ns as f64 / 1e3) };
    json!({ "p50_us": us(w.p50), "p90_us": us(w.p90), "p99_us": us(w.p99), "max_us": us(w.max), "count": w.count })
}

pub fn to_json(prefix: &str, h: &StackHealth) -> Value {
    let p = h.p as usize;
    let processes: Vec<Value> = h
        .roles
        .iter()
        .map(|r| {
            let silent = if r.silent_ns == u64::MAX { Value::Null } else { json!(round_ns(r.silent_ns as f64 / 1e9)) };
            json!({ "role": role::name(r.role), "state": state_name(r), "pid": r.pid, "silent_s": silent })
        })
        .collect();
    let parameters: Vec<Value> = (0..p)
        .map(|i| {
            json!({
                "name": name_of(&h.names[i]), "unit": name_of(&h.units[i]), "theta_hat": num(h.theta_hat[i]), "rho_l": num(h.rho_l[i]),
                "rho_u": num(h.rho_u[i]), "beta_l": num(h.beta_l[i]), "beta_u": num(h.beta_u[i]),
                "rho_l0": num(h.rho_l0[i]), "rho_u0": num(h.rho_u0[i]), "theta_true": num(h.theta_true[i]),
            })
        })
        .collect();
    json!({
        "prefix": prefix, "run_id": h.header.run_id, "seq": h.header.seq,
        "mode": if h.mode == 1 { "lockstep" } else { "realtime" },
        "t_s": round_ns(h.t), "duration_s": h.duration_s, "control_period_s": h.control_period_s,
        "rate_hz": h.rate_hz, "sample_k": h.sample_k, "steps": h.steps,
        "processes": processes,
        "late_periods": h.late_periods, "periods_on_horizon": h.periods_on_horizon,
        "safe_stops": h.safe_stops, "periods_in_safe_stop": h.periods_in_safe_stop,
        "samples_lost": h.samples_lost,
        "bounds_received": h.bounds_received, "obe_updates": h.obe_updates, "obe_divergences": h.obe_divergences,
        "round_trip": latency(&h.round_trip), "compute": latency(&h.compute),
        "e_abs_max_m": num(h.e_abs_max), "u_last_n": num(h.u_last), "u_max_n": num(h.u_max),
        "parameters": parameters,
    })
}
