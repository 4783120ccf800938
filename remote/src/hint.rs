//! What `smiarc run --remote` says when the far identifier never answered: what it waited
//! for (the identifier over Zenoh, through the stack-side bridge), the endpoints the
//! bridge used, and what to start on the identifier's host (docs/distributed.md).

/// The far side's Zenoh options for the stack side's `zargs` (as `run --remote` passes
/// them): a listened endpoint is connected to (a wildcard address as `STACK_HOST`), a
/// connected one is listened on, scouting stays scouting.
fn far_side_zenoh(zargs: &[String]) -> Vec<String> {
    let mut far = vec![];
    let mut it = zargs.iter();
    while let Some(a) = it.next() {
        match (a.as_str(), it.clone().next()) {
            ("--zenoh-listen", Some(e)) => {
                let e = e.replace("0.0.0.0", "STACK_HOST").replace("[::]", "STACK_HOST");
                far.extend(["--zenoh-connect".to_string(), e]);
                it.next();
            }
            ("--zenoh-connect", Some(e)) => {
                far.extend(["--zenoh-listen".to_string(), e.clone()]);
                it.next();
            }
            ("--zenoh-scout", _) => far.push("--zenoh-scout".into()),
            _ => {}
        }
    }
    far
}

/// The endpoints of `zargs` in words.
fn endpoints(zargs: &[String]) -> String {
    let pick = |flag: &str| -> Vec<&str> { zargs.windows(2).filter(|w| w[0] == flag).map(|w| w[1].as_str()).collect() };
    let (listen, connect) = (pick("--zenoh-listen"), pick("--zenoh-connect"));
    let mut parts = vec![];
    if !listen.is_empty() {
        parts.push(format!("listened on {}", listen.join(", ")));
    }
    if !connect.is_empty() {
        parts.push(format!("tried {}", connect.join(", ")));
    }
    if zargs.iter().any(|a| a == "--zenoh-scout") {
        parts.push("scouted by multicast".into());
    }
    if parts.is_empty() {
        "had no endpoint (give --zenoh-listen or --zenoh-connect)".into()
    } else {
        parts.join(" and ")
    }
}

/// Why a remote identifier was not READY within `timeout_s`, for the stack `prefix` whose
/// bridge got `zargs`, and what to start on the identifier's host.
pub fn identifier_not_ready(prefix: &str, zargs: &[String], timeout_s: f64) -> String {
    let far = far_side_zenoh(zargs).join(" ");
    format!(
        "identifier not ready within {timeout_s} s: no identifier answered over Zenoh (the stack-side bridge {}; \
         see bridge.log); on the identifier's host start `smiarc zenoh-bridge --side identifier --spawn-identifier \
         --stack-prefix {prefix} --prefix {prefix}-id {far}` (docs/distributed.md), or give --peer-timeout more time",
        endpoints(zargs)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn the_far_side_connects_where_the_stack_listens() {
        let z = words("--zenoh-listen tcp/0.0.0.0:7447 --zenoh-connect tcp/10.0.0.2:7448 --zenoh-scout");
        assert_eq!(
            far_side_zenoh(&z).join(" "),
            "--zenoh-connect tcp/STACK_HOST:7447 --zenoh-listen tcp/10.0.0.2:7448 --zenoh-scout"
        );
        let m = identifier_not_ready("axis1", &z, 3.0);
        assert!(m.starts_with("identifier not ready within 3 s: no identifier answered over Zenoh"), "{m}");
        assert!(m.contains("listened on tcp/0.0.0.0:7447 and tried tcp/10.0.0.2:7448 and scouted by multicast"), "{m}");
        assert!(m.contains("--stack-prefix axis1 --prefix axis1-id --zenoh-connect tcp/STACK_HOST:7447"), "{m}");
        assert!(identifier_not_ready("p", &[], 1.0).contains("had no endpoint"));
    }
}
