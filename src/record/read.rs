//! Reads `run.mcap` back as the trace's columns (`t, x, xdot, x_d, e, u, θ̂…, ρ̂…, β…,
//! u_applied`, named as in trace.csv), from the `/controller/telemetry` channel, for
//! `smiarc identify` and `smiarc plot`. Both encodings are read (by the channel's
//! message encoding).

use super::encode::{decode_protobuf, Decoded};
use super::error::{DecodeError, RecordError};
use super::schema::Recorded;
use smiarc_contract::messages::Telemetry;
use std::path::Path;

/// The trace's columns: names as in trace.csv's header, one vector per column.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Columns {
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
}

impl Columns {
    pub fn rows(&self) -> usize {
        self.cols.first().map_or(0, Vec::len)
    }

    /// Row-major copy (for `identify`).
    pub fn to_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows()).map(|r| self.cols.iter().map(|c| c[r]).collect()).collect()
    }
}

/// Whether `path` starts with the MCAP magic.
pub fn is_mcap(path: &Path) -> bool {
    use std::io::Read;
    let mut magic = [0u8; 8];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut magic)).is_ok() && magic == mcap::MAGIC
}

/// One telemetry message as (field name → value).
fn fields(enc: &str, data: &[u8]) -> Result<Vec<Decoded>, DecodeError> {
    match enc {
        "protobuf" => decode_protobuf::<Telemetry>(data),
        "json" => {
            let v: serde_json::Value = serde_json::from_slice(data)?;
            let f = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN);
            Ok(Telemetry::FIELDS
                .iter()
                .map(|fd| match &v[fd.name] {
                    serde_json::Value::Array(a) => Decoded::Floats(a.iter().map(f).collect()),
                    x if x.is_u64() => Decoded::Int(x.as_u64().unwrap_or(0)),
                    x => Decoded::Float(f(x)),
                })
                .collect())
        }
        e => Err(DecodeError::Encoding(e.into())),
    }
}

fn field<'a>(vals: &'a [Decoded], name: &str) -> &'a Decoded {
    let i = Telemetry::FIELDS.iter().position(|f| f.name == name).unwrap_or(0);
    &vals[i]
}

fn float(d: &Decoded) -> f64 {
    match d {
        Decoded::Float(x) => *x,
        Decoded::Int(i) => *i as f64,
        _ => f64::NAN,
    }
}

/// Reads the trace columns of `path` for a model of order `order` with `names` parameters.
pub fn read_trace(path: &Path, order: usize, names: &[String]) -> Result<Columns, RecordError> {
    let buf = std::fs::read(path).map_err(|source| RecordError::Read { path: path.into(), source })?;
    let p = names.len();
    let mut header = vec!["t".to_string()];
    header.extend(crate::trace::state_names(order));
    header.extend(["x_d", "e", "u"].map(String::from));
    for g in ["theta_hat", "rho_l", "rho_u", "beta_l", "beta_u"] {
        header.extend(names.iter().map(|n| format!("{g}_{n}")));
    }
    header.push("u_applied".into());
    let mut cols: Vec<Vec<f64>> = vec![vec![]; header.len()];
    let mcap_err = |source| RecordError::Mcap { path: path.into(), source };
    let decode_err = |source| RecordError::Decode { path: path.into(), source };
    let stream = mcap::MessageStream::new(&buf).map_err(mcap_err)?;
    for m in stream {
        let m = m.map_err(mcap_err)?;
        if m.channel.topic != Telemetry::TOPIC {
            continue;
        }
        let v = fields(&m.channel.message_encoding, &m.data).map_err(decode_err)?;
        let mut row = vec![float(field(&v, "t"))];
        let arr = |name: &str, n: usize| -> Result<Vec<f64>, RecordError> {
            match field(&v, name) {
                Decoded::Floats(a) if a.len() == n => Ok(a.clone()),
                Decoded::Floats(a) if a.is_empty() => Ok(vec![0.0; n]), // proto3: all zero
                _ => Err(decode_err(DecodeError::Length { name: name.into(), n })),
            }
        };
        row.extend(arr("xbar", order)?);
        row.extend(["x_d", "e", "u"].map(|f| float(field(&v, f))));
        for g in ["theta_hat", "rho_l", "rho_u", "beta_l", "beta_u"] {
            row.extend(arr(g, p)?);
        }
        row.push(float(field(&v, "u_applied")));
        for (c, x) in cols.iter_mut().zip(row) {
            c.push(x);
        }
    }
    Ok(Columns { names: header, cols })
}
