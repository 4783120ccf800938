//! `smiarc run --live`: a WebSocket client (tungstenite) connects with the Foxglove
//! WebSocket protocol's subprotocol (`foxglove.sdk.v1`, the name the `foxglove` crate
//! serves it under; `foxglove.websocket.v1` is the protocol's older name) during a 2 s real-time run of the paper scenario (10 kHz), sees
//! the advertised channels with the recording's protobuf schemas, subscribes to all of
//! them and receives messages: telemetry, samples and commands decimated to at most 1 kHz,
//! decodable with the recording's field tables, and the bounds.

mod common;
use common::*;
use smiarc::record::encode::{decode_protobuf, Decoded, Encoding};
use smiarc::record::mcap::Channel;
use smiarc::record::schema::Recorded;
use smiarc_contract::messages::{PlantSample, Telemetry};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

const TOPICS: [&str; 5] =
    ["/plant/sample", "/controller/command", "/controller/telemetry", "/identifier/bounds", "/process/status"];

/// Standard base64 (the protocol's schema field).
fn base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = s.bytes().filter(|&c| c != b'=').map(val).collect();
    let mut out = vec![];
    for q in digits.chunks(4) {
        let n = q.iter().enumerate().fold(0u32, |n, (i, d)| n | (u32::from(*d) << (18 - 6 * i)));
        out.extend_from_slice(&n.to_be_bytes()[1..q.len()]);
    }
    out
}

/// The `ws://…` the launcher prints on stderr.
fn server_url(child: &mut std::process::Child) -> (String, std::thread::JoinHandle<String>) {
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let rest = std::thread::spawn(move || {
        let mut log = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(u) = line.strip_prefix("live: Foxglove WebSocket server on ") {
                let _ = tx.send(u.to_string());
            }
            log.push_str(&line);
            log.push('\n');
        }
        log
    });
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(u) => (u, rest),
        Err(_) => {
            let _ = child.kill();
            panic!("no live server announced:\n{}", rest.join().unwrap_or_default());
        }
    }
}

fn int(d: &Decoded) -> u64 {
    match d {
        Decoded::Int(v) => *v,
        other => panic!("not an integer: {other:?}"),
    }
}

fn float(d: &Decoded) -> f64 {
    match d {
        Decoded::Float(v) => *v,
        other => panic!("not a float: {other:?}"),
    }
}

/// A field's slot in a recorded table.
fn slot(fields: &[smiarc::record::schema::Field], name: &str) -> usize {
    fields.iter().position(|f| f.name == name).unwrap()
}

#[test]
fn a_foxglove_client_sees_the_channels_subscribes_and_receives_the_run() {
    let _g = spin_lock();
    let p = prefix("live");
    let _r = Reaper(p.clone());
    let d = TempDir::new("live");
    let out = d.join("run");
    let mut child = spawn(&[
        "run",
        "--duration",
        "2",
        "--prefix",
        &p,
        "--live",
        "127.0.0.1:0",
        "--quiet",
        "--no-mcap",
        "--trace-every",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (url, log) = server_url(&mut child);
    let addr = url.strip_prefix("ws://").unwrap().to_string();
    let stream = TcpStream::connect(&addr).unwrap();
    stream.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
    let mut req = url.as_str().into_client_request().unwrap();
    // the foxglove crate (0.30) serves the protocol as `foxglove.sdk.v1` (the Foxglove
    // app offers it); the older name `foxglove.websocket.v1` is offered too and refused
    req.headers_mut().insert("sec-websocket-protocol", "foxglove.websocket.v1, foxglove.sdk.v1".parse().unwrap());
    let (mut ws, resp) = tungstenite::client(req, stream).expect("WebSocket handshake");
    assert_eq!(resp.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");

    let until = Instant::now() + Duration::from_secs(30);
    let mut info = None;
    let mut channels: BTreeMap<u64, serde_json::Value> = BTreeMap::new();
    let mut subscribed = false;
    // subscription id (= channel id) → (log time, payload) of each message received
    let mut got: BTreeMap<u64, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    while Instant::now() < until {
        let msg = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if child.try_wait().unwrap().is_some() {
                    break;
                }
                continue;
            }
            Err(_) => break, // the run ended: the server closed the connection
        };
        match msg {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                match v["op"].as_str() {
                    Some("serverInfo") => info = Some(v),
                    Some("advertise") => {
                        for c in v["channels"].as_array().unwrap() {
                            channels.insert(c["id"].as_u64().unwrap(), c.clone());
                        }
                    }
                    _ => {}
                }
            }
            Message::Binary(b) => {
                assert_eq!(b[0], 0x01, "a message-data frame");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
                let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                got.entry(sub).or_default().push((log_time, b[13..].to_vec()));
            }
            _ => {}
        }
        if !subscribed && channels.len() == TOPICS.len() {
            let subs: Vec<_> = channels.keys().map(|id| serde_json::json!({ "id": id, "channelId": id })).collect();
            let m = serde_json::json!({ "op": "subscribe", "subscriptions": subs }).to_string();
            ws.send(Message::Text(m.into())).unwrap();
            subscribed = true;
        }
    }
    let status = wait_output(child, Duration::from_secs(30), &["run", "--live"]).status;
    let log = log.join().unwrap();
    assert!(status.success(), "the run failed:\n{log}");

    let info = info.expect("a serverInfo message");
    assert_eq!(info["name"], "smiarc", "{info}");
    let by_topic: BTreeMap<&str, (u64, &serde_json::Value)> =
        channels.iter().map(|(id, c)| (c["topic"].as_str().unwrap(), (*id, c))).collect();
    let mut want = TOPICS.to_vec();
    want.sort();
    assert_eq!(by_topic.keys().copied().collect::<Vec<_>>(), want, "{channels:?}");
    for c in Channel::ALL.into_iter().filter(|c| *c != Channel::Events) {
        let (_, adv) = by_topic[c.topic()];
        assert_eq!((adv["encoding"].as_str(), adv["schemaEncoding"].as_str()), (Some("protobuf"), Some("protobuf")));
        assert_eq!(adv["schemaName"], c.schema_name());
        assert_eq!(base64(adv["schema"].as_str().unwrap()), c.schema(Encoding::Protobuf), "{}", c.topic());
    }

    let msgs = |topic: &str| got.get(&by_topic[topic].0).cloned().unwrap_or_default();
    let tel = msgs("/controller/telemetry");
    assert!(tel.len() >= 100, "{} telemetry messages in a 2 s run\n{log}", tel.len());
    assert!(tel.len() <= 2_100, "{} telemetry messages: more than 1 kHz for 2 s", tel.len());
    let f = Telemetry::FIELDS;
    let ks: Vec<u64> =
        tel.iter().map(|(_, b)| int(&decode_protobuf::<Telemetry>(b).unwrap()[slot(f, "sample_k")])).collect();
    for w in ks.windows(2) {
        assert!(
            w[1] >= w[0] + 10,
            "samples {} then {}: a 10 kHz stream goes out every 10th period at most",
            w[0],
            w[1]
        );
    }
    for w in tel.windows(2) {
        assert!(w[1].0 >= w[0].0 + 1_000_000, "log times {} then {}: less than 1 ms apart", w[0].0, w[1].0);
    }
    for (_, b) in &tel {
        let v = decode_protobuf::<Telemetry>(b).unwrap();
        let (k, t) = (int(&v[slot(f, "sample_k")]), float(&v[slot(f, "t")]));
        assert!((t - k as f64 * 1e-4).abs() < 1e-9, "t = {t} at sample {k}");
    }
    // the samples are the telemetry's, one for one
    let fs = PlantSample::FIELDS;
    let sk: Vec<u64> = msgs("/plant/sample")
        .iter()
        .map(|(_, b)| int(&decode_protobuf::<PlantSample>(b).unwrap()[slot(fs, "k")]))
        .collect();
    assert_eq!(sk, ks);
    assert_eq!(msgs("/controller/command").len(), tel.len());
    // bounds every T = 20 ms
    let nb = msgs("/identifier/bounds").len();
    assert!(nb >= 10, "{nb} bounds messages");
    eprintln!("live: {} telemetry (samples {}..={}), {nb} bounds messages", tel.len(), ks[0], ks[ks.len() - 1]);
}
