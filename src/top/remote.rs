//! `smiarc top` over Zenoh: the stacks whose bridge forwards their health
//! (`smiarc/<prefix>/health`, smiarc-remote's `watch`), listed, or one of them watched.

use super::{snapshot, TopError, TopOptions};
use smiarc_contract::health::StackHealth;
use smiarc_remote::watch::Watch;
use smiarc_remote::ZenohArgs;

/// `--once`: every stack seen within `--wait` (JSON: `{"transport": "zenoh", "stacks":
/// [prefix…], "snapshots": {prefix: snapshot}}`), or the one `--prefix` names (its snapshot);
/// without `--json` each as text.
pub fn once(o: &TopOptions, z: &ZenohArgs) -> Result<(), TopError> {
    let mut w = Watch::open(z)?;
    w.gather(o.wait_s, o.prefix.as_deref());
    w.latest.retain(|_, h| super::attach::valid(h));
    let j = match &o.prefix {
        Some(p) => match w.latest.get(p) {
            Some(h) => snapshot::to_json(p, h),
            None => return Err(TopError::NoRemoteHealth { prefix: p.clone(), wait_s: o.wait_s }),
        },
        None => {
            if w.latest.is_empty() {
                return Err(TopError::NoRemoteStack { wait_s: o.wait_s });
            }
            let snaps: serde_json::Map<String, serde_json::Value> =
                w.latest.iter().map(|(p, h)| (p.clone(), snapshot::to_json(p, h))).collect();
            serde_json::json!({ "transport": "zenoh", "stacks": w.latest.keys().collect::<Vec<_>>(), "snapshots": snaps })
        }
    };
    if o.json {
        println!("{j}");
    } else {
        // the stack --prefix names, or every one seen, each as text
        let shown = w.latest.iter().filter(|(p, _)| o.prefix.is_none() || o.prefix.as_ref() == Some(*p));
        let texts: Vec<String> = shown.map(|(p, h)| super::text::to_text(p, h)).collect();
        print!("{}", texts.join("\n"));
    }
    Ok(())
}

/// The stack to watch live (the given one, or the only one seen within 3 s) and its
/// source of health messages.
pub fn attach(z: &ZenohArgs, prefix: Option<&str>) -> Result<(String, impl FnMut() -> Option<StackHealth>), TopError> {
    let mut w = Watch::open(z)?;
    w.gather(3.0, prefix);
    let p = match prefix {
        Some(p) => p.to_string(),
        None => match w.latest.keys().collect::<Vec<_>>().as_slice() {
            [one] => one.to_string(),
            [] => return Err(TopError::NoRemoteStack { wait_s: 3.0 }),
            many => return Err(TopError::SeveralStacks(many.iter().map(|s| s.to_string()).collect())),
        },
    };
    let name = p.clone();
    let mut last_t = f64::NEG_INFINITY;
    let source = move || {
        w.poll();
        let h = *w.latest.get(&p)?;
        (h.t != last_t && super::attach::valid(&h)).then(|| {
            last_t = h.t;
            h
        })
    };
    Ok((name, source))
}
