//! What the recording and live-view tests share: the `murmur` binary, a short scenario
//! whose actuator link shows every fate, reading `run.mcap` back with the `mcap` crate, and
//! a minimal Foxglove WebSocket client (tungstenite, subprotocol `foxglove.sdk.v1`).

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The workspace's `scenarios/paper.toml`.
pub fn paper() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml")
}

/// A 4 s run (steady state from 1 s) over the paper's ideal links: long enough, paced at
/// real speed, for a client that connects a second late to see most of it live.
pub const SHORT: [&str; 4] = [
    "--set",
    "time.horizon_s=4",
    "--set",
    "time.steady_state_from_s=1",
];

/// A 2 s run (steady state from 1 s) whose actuator link delivers, loses (Bernoulli 30 %),
/// drops (FIFO of 2 at 4 kbit/s) and leaves messages unsent.
pub const SHORT_LOSSY: [&str; 6] = [
    "--set",
    "time.horizon_s=2",
    "--set",
    "time.steady_state_from_s=1",
    "--set",
    "links.actuator.custom={ propagation = { kind = \"fixed\", delay_s = 0.02 }, \
     bitrate_bps = 4000.0, queue = { kind = \"fifo\", capacity = 2 }, \
     loss = { kind = \"bernoulli\", p = 0.3 } }",
];

/// The `murmur` binary with `args`.
pub fn murmur(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_murmur"));
    c.args(args).stdin(Stdio::null());
    c
}

/// Runs `murmur` to its end (at most `timeout`), returning its output.
pub fn run_murmur(args: &[&str], timeout: Duration) -> Output {
    let child = murmur(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start murmur");
    wait_output(child, timeout)
}

/// Waits for `child` at most `timeout` (killing it then), and collects its output.
pub fn wait_output(mut child: Child, timeout: Duration) -> Output {
    let deadline = Instant::now() + timeout;
    loop {
        if child.try_wait().expect("try_wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "murmur did not finish within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Panics with murmur's output unless it succeeded.
pub fn assert_ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed: {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A fresh folder, removed on drop.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("murmur-record-")
        .tempdir()
        .expect("tempdir")
}

/// A murmur that serves a live view on a port it chose itself (`127.0.0.1:0`): the port
/// is read from the line murmur prints on stderr, so no other process can take it between
/// the test choosing it and murmur binding it (as a port picked by the test could).
pub struct LiveChild {
    child: Child,
    /// The port murmur's live view listens on.
    pub port: u16,
    stderr: std::thread::JoinHandle<Vec<u8>>,
}

impl LiveChild {
    /// Starts `cmd` (which must hold `--live=127.0.0.1:0`) and waits until `deadline` for
    /// the line that says `… on ws://127.0.0.1:PORT` (the live view's or the replay's).
    pub fn spawn(mut cmd: Command, deadline: Instant) -> Self {
        use std::io::BufRead;
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start murmur");
        let pipe = child.stderr.take().expect("stderr is piped");
        let (tx, rx) = std::sync::mpsc::channel();
        let stderr = std::thread::spawn(move || {
            let mut all = Vec::new();
            for line in std::io::BufReader::new(pipe).lines() {
                let Ok(line) = line else { break };
                if let Some(port) = line
                    .split(" on ws://127.0.0.1:")
                    .nth(1)
                    .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
                    .and_then(|p| p.parse::<u16>().ok())
                {
                    let _ = tx.send(port);
                }
                all.extend_from_slice(line.as_bytes());
                all.push(b'\n');
            }
            all
        });
        let wait = deadline.saturating_duration_since(Instant::now());
        let port = match rx.recv_timeout(wait) {
            Ok(p) => p,
            Err(_) => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("output");
                panic!(
                    "murmur printed no live view address\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&stderr.join().unwrap_or_default())
                );
            }
        };
        Self {
            child,
            port,
            stderr,
        }
    }

    /// Waits for murmur to end (killing it after `timeout`), with all it printed.
    pub fn wait(self, timeout: Duration) -> Output {
        let mut out = wait_output(self.child, timeout);
        out.stderr = self.stderr.join().unwrap_or_default();
        out
    }
}

/// A recording read back with the `mcap` crate.
pub struct Recording {
    /// topic → (message encoding, schema name, schema encoding).
    pub channels: BTreeMap<String, (String, String, String)>,
    /// topic → its schema's bytes.
    pub schemas: BTreeMap<String, Vec<u8>>,
    /// topic → (log time, data), in file order.
    pub messages: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    /// The summary section's message count.
    pub summary_count: u64,
}

impl Recording {
    pub fn read(path: &Path) -> Self {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let summary = mcap::Summary::read(&bytes)
            .expect("a readable summary")
            .expect("a summary section");
        let mut channels = BTreeMap::new();
        let mut schemas = BTreeMap::new();
        for c in summary.channels.values() {
            let s = c.schema.as_ref().expect("every channel has a schema");
            channels.insert(
                c.topic.clone(),
                (
                    c.message_encoding.clone(),
                    s.name.clone(),
                    s.encoding.clone(),
                ),
            );
            schemas.insert(c.topic.clone(), s.data.to_vec());
        }
        let mut messages: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).expect("a message stream") {
            let m = m.expect("a message");
            messages
                .entry(m.channel.topic.clone())
                .or_default()
                .push((m.log_time, m.data.into_owned()));
        }
        let summary_count = summary.stats.as_ref().map_or(0, |s| s.message_count);
        Self {
            channels,
            schemas,
            messages,
            summary_count,
        }
    }

    pub fn count(&self, topic: &str) -> usize {
        self.messages.get(topic).map_or(0, Vec::len)
    }

    /// The field names of `topic`'s schema (JSON Schema properties, or the fields of a
    /// flat protobuf message).
    pub fn fields(&self, topic: &str) -> Vec<String> {
        let (_, name, enc) = &self.channels[topic];
        let data = &self.schemas[topic];
        if enc == "jsonschema" {
            let v: serde_json::Value = serde_json::from_slice(data).unwrap();
            v["properties"]
                .as_object()
                .unwrap()
                .keys()
                .cloned()
                .collect()
        } else {
            proto_fields(data, name)
                .into_iter()
                .map(|f| f.name().to_string())
                .collect()
        }
    }

    /// `topic`'s messages as JSON values: JSON as it is, flat protobuf messages decoded
    /// with their schema (an absent optional field is null).
    pub fn json(&self, topic: &str) -> Vec<serde_json::Value> {
        let Some(msgs) = self.messages.get(topic) else {
            return Vec::new();
        };
        let (enc, name, _) = &self.channels[topic];
        if enc == "json" {
            return msgs
                .iter()
                .map(|(_, d)| serde_json::from_slice(d).expect("a JSON message"))
                .collect();
        }
        let fields = proto_fields(&self.schemas[topic], name);
        msgs.iter().map(|(_, d)| decode_flat(d, &fields)).collect()
    }
}

/// The fields of message `full_name` (`package.Name`) in a serialised FileDescriptorSet.
fn proto_fields(set: &[u8], full_name: &str) -> Vec<prost_types::FieldDescriptorProto> {
    use prost::Message;
    let set = prost_types::FileDescriptorSet::decode(set).expect("a FileDescriptorSet");
    for file in &set.file {
        for m in &file.message_type {
            if format!("{}.{}", file.package(), m.name()) == full_name {
                return m.field.clone();
            }
        }
    }
    panic!("no message {full_name} in its schema");
}

/// Decodes a protobuf message of scalar fields (doubles, unsigned varints, strings).
fn decode_flat(mut b: &[u8], fields: &[prost_types::FieldDescriptorProto]) -> serde_json::Value {
    use prost_types::field_descriptor_proto::Type;
    fn varint(b: &mut &[u8]) -> u64 {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = b[0];
            *b = &b[1..];
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                break;
            }
        }
        v
    }
    let mut out = serde_json::Map::new();
    while !b.is_empty() {
        let key = varint(&mut b);
        let (num, wire) = ((key >> 3) as i32, key & 7);
        let f = fields
            .iter()
            .find(|f| f.number() == num)
            .unwrap_or_else(|| panic!("field {num} is not in the schema"));
        let v: serde_json::Value = match wire {
            0 => varint(&mut b).into(),
            1 => {
                let x = f64::from_le_bytes(b[..8].try_into().unwrap());
                b = &b[8..];
                x.into()
            }
            2 => {
                let n = varint(&mut b) as usize;
                let s = std::str::from_utf8(&b[..n]).unwrap().to_string();
                b = &b[n..];
                s.into()
            }
            other => panic!("wire type {other}"),
        };
        out.insert(f.name().to_string(), v);
    }
    for f in fields {
        if !out.contains_key(f.name()) {
            let v = if f.proto3_optional() {
                serde_json::Value::Null
            } else {
                match f.r#type() {
                    Type::Double | Type::Float => 0.0.into(),
                    Type::String => "".into(),
                    _ => 0.into(),
                }
            };
            out.insert(f.name().to_string(), v);
        }
    }
    serde_json::Value::Object(out)
}

/// A Foxglove WebSocket client (protocol `foxglove.sdk.v1`).
pub struct WsClient {
    ws: tungstenite::WebSocket<TcpStream>,
    /// topic → channel id, from the server's `advertise`.
    pub channels: BTreeMap<String, u64>,
}

impl WsClient {
    /// Connects to `127.0.0.1:port`, retrying until `deadline`, and reads messages until
    /// every topic in `want` has been advertised.
    pub fn connect(port: u16, want: &[&str], deadline: Instant) -> Self {
        let stream = loop {
            match TcpStream::connect(("127.0.0.1", port)) {
                Ok(s) => break s,
                Err(e) => {
                    assert!(Instant::now() < deadline, "no server on {port}: {e}");
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        };
        stream
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
            "ws://127.0.0.1:{port}"
        ))
        .unwrap();
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, _) = tungstenite::client(req, stream).expect("WebSocket handshake");
        let mut c = Self {
            ws,
            channels: BTreeMap::new(),
        };
        while !want.iter().all(|t| c.channels.contains_key(*t)) {
            assert!(
                Instant::now() < deadline,
                "not advertised by the deadline: {want:?}; got {:?}",
                c.channels
            );
            if matches!(c.read_one(deadline), Step::Closed) {
                panic!("the server closed before advertising {want:?}");
            }
        }
        c
    }

    /// Subscribes to `topic` with subscription id `sub`.
    pub fn subscribe(&mut self, topic: &str, sub: u32) {
        let id = self.channels[topic];
        let msg = serde_json::json!({
            "op": "subscribe",
            "subscriptions": [{ "id": sub, "channelId": id }],
        });
        self.ws
            .send(tungstenite::Message::Text(msg.to_string().into()))
            .expect("send subscribe");
    }

    /// The next message data (subscription id, log time, payload), noting
    /// advertisements meanwhile; `None` if nothing came before `deadline` or the server
    /// closed.
    pub fn next(&mut self, deadline: Instant) -> Option<(u32, u64, Vec<u8>)> {
        loop {
            match self.read_one(deadline) {
                Step::Data(d) => return Some(d),
                Step::Other => {}
                Step::Closed | Step::Timeout => return None,
            }
        }
    }

    /// Reads one WebSocket message (or times out at `deadline`).
    fn read_one(&mut self, deadline: Instant) -> Step {
        while Instant::now() < deadline {
            match self.ws.read() {
                Ok(tungstenite::Message::Text(t)) => {
                    let v: serde_json::Value = serde_json::from_str(&t).expect("JSON op");
                    if v["op"] == "advertise" {
                        for ch in v["channels"].as_array().expect("channels") {
                            self.channels.insert(
                                ch["topic"].as_str().unwrap().to_string(),
                                ch["id"].as_u64().unwrap(),
                            );
                        }
                    }
                    return Step::Other;
                }
                Ok(tungstenite::Message::Binary(b)) if b.first() == Some(&1) && b.len() >= 13 => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    return Step::Data((sub, t, b[13..].to_vec()));
                }
                Ok(tungstenite::Message::Close(_)) => return Step::Closed,
                Ok(_) => return Step::Other,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    return Step::Closed
                }
                Err(e) => panic!("WebSocket: {e}"),
            }
        }
        Step::Timeout
    }
}

enum Step {
    Data((u32, u64, Vec<u8>)),
    Other,
    Closed,
    Timeout,
}

/// Collects `/vehicle/pose` messages (log time, pose timestamp in ns, wall time of
/// arrival) from a live view on `port` until `n` have arrived, the server closes, or
/// `deadline`.
pub fn vehicle_poses(port: u16, n: usize, deadline: Instant) -> Vec<(u64, u64, Instant)> {
    use prost::Message;
    let mut c = WsClient::connect(port, &["/vehicle/pose"], deadline);
    c.subscribe("/vehicle/pose", 7);
    let mut poses = Vec::new();
    while poses.len() < n {
        let Some((sub, t, data)) = c.next(deadline) else {
            break;
        };
        assert_eq!(sub, 7, "only /vehicle/pose was subscribed");
        let p = foxglove::messages::PoseInFrame::decode(data.as_slice()).expect("a PoseInFrame");
        assert_eq!(p.frame_id, "world");
        let stamp = p.timestamp.expect("a timestamp");
        poses.push((t, stamp_ns(&stamp), Instant::now()));
    }
    poses
}

/// A Foxglove timestamp in ns.
pub fn stamp_ns(t: &foxglove::messages::Timestamp) -> u64 {
    t.total_nanos()
}

/// A source file newer than `exe` (from cargo's dep-info next to it), if any.
pub fn stale_source(exe: &Path) -> Option<PathBuf> {
    let built = std::fs::metadata(exe).and_then(|m| m.modified()).ok()?;
    let mut dep = exe.as_os_str().to_owned();
    dep.push(".d");
    let text = std::fs::read_to_string(PathBuf::from(dep)).ok()?;
    let (_, deps) = text.split_once(": ")?;
    let deps = deps.replace("\\\n", " ").replace("\\ ", "\u{0}");
    deps.split_whitespace()
        .map(|s| PathBuf::from(s.replace('\u{0}', " ")))
        .find(|src| {
            std::fs::metadata(src)
                .and_then(|m| m.modified())
                .is_ok_and(|t| t > built)
        })
}

/// Panics, saying how to build them, unless the node binaries next to `murmur` exist and
/// are newer than their sources (`cargo test -p murmur-launcher` does not build them).
pub fn require_node_binaries() {
    let dir = Path::new(env!("CARGO_BIN_EXE_murmur")).parent().unwrap();
    for name in ["murmur-plant", "murmur-controller"] {
        let p = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
        let how = "the two-process tests need the node binaries built from the current sources: \
                   run `cargo test --workspace`, or `cargo build --workspace` first";
        assert!(p.is_file(), "{} not found; {how}", p.display());
        if let Some(src) = stale_source(&p) {
            panic!("{} is older than {}; {how}", p.display(), src.display());
        }
    }
}
