//! What `run.mcap` records of each message type: one table per type, the only place
//! where the recorded fields are named. The protobuf descriptor, the JSON schema, both
//! encoders and the reader are all driven by these tables, so they cannot disagree.
//!
//! Each table is a view of a `#[repr(C)]` type of `smiarc_contract::messages` (the one
//! source of truth of the layouts): its header flattened into `seq`, `stamp_ns`, `run_id`,
//! fixed-size arrays cut to their meaningful entries (`order` states, `p` parameters).
//! [`Event`] is the one recorded type that is no contract message (the launcher's run
//! events, e.g. "identifier exited"). The command horizon (`Horizon`) is not recorded:
//! the launcher would have to subscribe to it, which adds a delivery to the controller's
//! loop (docs/recording.md).

use smiarc_contract::messages::{Bounds, Command, PlantSample, ProcessStatus, Telemetry};

/// The type of a recorded field (protobuf scalar types; `F64s` is a packed `repeated double`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    U64,
    U32,
    F64,
    F64s,
    Str,
}

/// One recorded field: its name (protobuf and JSON), protobuf field number and type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub number: u32,
    pub kind: Kind,
}

/// A field's value as the encoders see it.
#[derive(Debug, Clone, Copy)]
pub enum Value<'a> {
    U64(u64),
    U32(u32),
    F64(f64),
    F64s(&'a [f64]),
    Str(&'a str),
}

/// What receives a message's fields, in table order.
pub trait Sink {
    fn put(&mut self, f: &Field, v: Value<'_>);
}

/// A recorded message type: its schema name, channel topic and field table.
pub trait Recorded {
    /// Fully qualified protobuf name, also the JSON schema's title (`smiarc.PlantSample`).
    const NAME: &'static str;
    /// The MCAP channel's topic.
    const TOPIC: &'static str;
    const FIELDS: &'static [Field];
    /// Hands every field of `self` to `sink`, in the order of [`Recorded::FIELDS`].
    fn visit<S: Sink>(&self, sink: &mut S);
}

/// A launcher event (a process that exited, an identifier lost, the run's end).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Run time, s (plant time where known).
    pub t: f64,
    pub text: String,
}

/// Declares a [`Recorded`] impl: `number name: Kind = expression` per field, where the
/// expression reads the message bound to `$m`.
macro_rules! recorded {
    ($ty:ty, $name:literal, $topic:literal, |$m:ident| { $($num:literal $field:ident : $kind:ident = $val:expr),+ $(,)? }) => {
        impl Recorded for $ty {
            const NAME: &'static str = $name;
            const TOPIC: &'static str = $topic;
            const FIELDS: &'static [Field] = &[$(Field { name: stringify!($field), number: $num, kind: Kind::$kind }),+];
            fn visit<S: Sink>(&self, sink: &mut S) {
                let $m = self;
                let mut i = 0;
                $(
                    sink.put(&Self::FIELDS[i], Value::$kind($val));
                    i += 1;
                )+
                let _ = i;
            }
        }
    };
}

fn cut(a: &[f64], n: u32) -> &[f64] {
    &a[..(n as usize).min(a.len())]
}

recorded!(PlantSample, "smiarc.PlantSample", "/plant/sample", |m| {
    1 seq: U64 = m.header.seq,
    2 stamp_ns: U64 = m.header.stamp_ns,
    3 run_id: U64 = m.header.run_id,
    4 k: U64 = m.k,
    5 t: F64 = m.t,
    6 xbar: F64s = cut(&m.xbar, m.order),
    7 u_applied: F64 = m.u_applied,
    8 order: U32 = m.order,
    9 status: U32 = m.status,
});

recorded!(Command, "smiarc.Command", "/controller/command", |m| {
    1 seq: U64 = m.header.seq,
    2 stamp_ns: U64 = m.header.stamp_ns,
    3 run_id: U64 = m.header.run_id,
    4 sample_k: U64 = m.sample_k,
    5 u: F64 = m.u,
    6 status: U32 = m.status,
});

recorded!(Telemetry, "smiarc.Telemetry", "/controller/telemetry", |m| {
    1 seq: U64 = m.header.seq,
    2 stamp_ns: U64 = m.header.stamp_ns,
    3 run_id: U64 = m.header.run_id,
    4 sample_k: U64 = m.sample_k,
    5 t: F64 = m.t,
    6 xbar: F64s = cut(&m.xbar, m.order),
    7 x_d: F64 = m.x_d,
    8 e: F64 = m.e,
    9 s: F64 = m.s,
    10 u: F64 = m.u,
    11 u_unsat: F64 = m.u_unsat,
    12 h: F64 = m.h,
    13 u_applied: F64 = m.u_applied,
    14 compute_ns: U64 = m.compute_ns,
    15 order: U32 = m.order,
    16 p: U32 = m.p,
    17 flags: U32 = m.flags,
    18 plant_status: U32 = m.plant_status,
    19 theta_hat: F64s = cut(&m.theta_hat, m.p),
    20 rho_l: F64s = cut(&m.rho_l, m.p),
    21 rho_u: F64s = cut(&m.rho_u, m.p),
    22 beta_l: F64s = cut(&m.beta_l, m.p),
    23 beta_u: F64s = cut(&m.beta_u, m.p),
    24 sample_stamp_ns: U64 = m.sample_stamp_ns,
    25 samples_lost: U64 = m.samples_lost,
});

recorded!(Bounds, "smiarc.Bounds", "/identifier/bounds", |m| {
    1 seq: U64 = m.header.seq,
    2 stamp_ns: U64 = m.header.stamp_ns,
    3 run_id: U64 = m.header.run_id,
    4 smi_k: U64 = m.smi_k,
    5 sample_k: U64 = m.sample_k,
    6 p: U32 = m.p,
    7 status: U32 = m.status,
    8 beta_l: F64s = cut(&m.beta_l, m.p),
    9 beta_u: F64s = cut(&m.beta_u, m.p),
    10 theta_c: F64s = cut(&m.theta_c, m.p),
    11 diag_p: F64s = cut(&m.diag_p, m.p),
    12 updates: U64 = m.updates,
    13 skipped: U64 = m.skipped,
    14 divergences: U64 = m.divergences,
    15 resets: U64 = m.resets,
    16 samples_lost: U64 = m.samples_lost,
    17 residual_true: F64 = m.residual_true,
    18 evidence: U32 = m.evidence,
});

recorded!(ProcessStatus, "smiarc.ProcessStatus", "/process/status", |m| {
    1 seq: U64 = m.header.seq,
    2 stamp_ns: U64 = m.header.stamp_ns,
    3 run_id: U64 = m.header.run_id,
    4 role: U32 = m.role,
    5 state: U32 = m.state,
    6 detail: U64 = m.detail,
    7 pid: U64 = m.pid,
});

recorded!(Event, "smiarc.Event", "/events", |m| {
    1 t: F64 = m.t,
    2 text: Str = &m.text,
});

#[cfg(test)]
mod tests {
    use super::*;

    struct Names(Vec<&'static str>);
    impl Sink for Names {
        fn put(&mut self, f: &Field, _: Value<'_>) {
            self.0.push(f.name);
        }
    }

    fn check<T: Recorded + Default>() {
        let mut n = Names(vec![]);
        T::default().visit(&mut n);
        assert_eq!(n.0, T::FIELDS.iter().map(|f| f.name).collect::<Vec<_>>(), "{}", T::NAME);
        for (i, f) in T::FIELDS.iter().enumerate() {
            assert_eq!(f.number as usize, i + 1, "{}.{}: numbers are 1, 2, … in order", T::NAME, f.name);
        }
    }

    #[test]
    fn every_table_visits_its_fields_in_order() {
        check::<PlantSample>();
        check::<Command>();
        check::<Telemetry>();
        check::<Bounds>();
        check::<ProcessStatus>();
        let mut n = Names(vec![]);
        Event { t: 0.0, text: String::new() }.visit(&mut n);
        assert_eq!(n.0, ["t", "text"]);
    }
}
