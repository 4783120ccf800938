//! The Zenoh session of a bridge or a monitor: peer mode, explicit endpoints to listen on
//! and to connect to, multicast scouting only when asked (`--scout`: it finds peers on a
//! LAN where multicast works, and would also join unrelated sessions on a shared host).
//! Links are TCP (the only transport built in: `zenoh` with `transport_tcp` alone), so
//! what is sent arrives in order or the link is reported down; nothing is retransmitted
//! by smiarc itself.

use clap::Args;

/// How to reach the other side.
#[derive(Debug, Clone, Default, Args)]
pub struct ZenohArgs {
    /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh endpoint of the other side to connect to, e.g. tcp/10.0.0.1:7447 (repeatable;
    /// retried until it answers).
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Find peers by multicast scouting too (off by default).
    #[arg(long = "zenoh-scout")]
    pub scout: bool,
}

impl ZenohArgs {
    /// The arguments again, for a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = vec![];
        for l in &self.listen {
            v.extend(["--zenoh-listen".to_string(), l.clone()]);
        }
        for c in &self.connect {
            v.extend(["--zenoh-connect".to_string(), c.clone()]);
        }
        if self.scout {
            v.push("--zenoh-scout".into());
        }
        v
    }
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

/// The session's configuration.
pub fn config(a: &ZenohArgs) -> Result<zenoh::Config, crate::RemoteError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v).map_err(|e| crate::RemoteError::Config {
            key: k.to_string(),
            value: v.to_string(),
            source: e,
        })
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "listen/endpoints", &json_list(&a.listen))?;
    set(&mut c, "connect/endpoints", &json_list(&a.connect))?;
    set(&mut c, "scouting/multicast/enabled", if a.scout { "true" } else { "false" })?;
    Ok(c)
}

/// Opens the session (listening at once; connecting in the background, retried).
pub fn open(a: &ZenohArgs) -> Result<zenoh::Session, crate::RemoteError> {
    use zenoh::Wait;
    zenoh::open(config(a)?).wait().map_err(|e| crate::RemoteError::zenoh("cannot open the zenoh session", e))
}
