//! The JSON messages of murmur's own channels and their JSON Schemas.
//!
//! The poses, transforms and the scene use Foxglove's well-known protobuf schemas
//! (`foxglove.FrameTransform`, `foxglove.PoseInFrame`, `foxglove.SceneUpdate`). What has no
//! well-known schema is JSON (message encoding `json`, schema encoding `jsonschema`), one
//! flat object per message so that a Plot panel reads a field as `/topic.field`:
//!
//! | topic | schema | one message per |
//! | --- | --- | --- |
//! | `/tracking/errors` | `murmur.TrackingErrors` | trace row: `s1..s3`, `lower1..3` (−δ1μ), `upper1..3` (δ2μ), m |
//! | `/control/tau` | `murmur.ControlTau` | trace row: `tau_check_*` (τ̌ computed), `tau_*` (τ applied), N and N m |
//! | `/trigger/events` | `murmur.TriggerEvent` | trigger event: the τ̌ sent, the time since the previous event |
//! | `/links/sensor`, `/links/actuator` | `murmur.LinkEvent` | message offered to the link: a row of `links.csv` plus 0/1 flags |
//! | `/summary` | `murmur.Summary` | run: `summary.json` |
//!
//! Field names are the columns of `trace.csv` and `links.csv`, with their units.

use murmur_common::trace::{LinkEvent, TraceRow};
use serde::Serialize;

/// `/tracking/errors`: s and the funnel bounds at one sample.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrackingErrors {
    /// Sample time, s.
    pub t_s: f64,
    /// s1, m.
    pub s1: f64,
    /// s2, m.
    pub s2: f64,
    /// s3, m.
    pub s3: f64,
    /// −δ1,1 μ1, m.
    pub lower1: f64,
    /// −δ1,2 μ2, m.
    pub lower2: f64,
    /// −δ1,3 μ3, m.
    pub lower3: f64,
    /// δ2,1 μ1, m.
    pub upper1: f64,
    /// δ2,2 μ2, m.
    pub upper2: f64,
    /// δ2,3 μ3, m.
    pub upper3: f64,
}

impl From<&TraceRow> for TrackingErrors {
    fn from(r: &TraceRow) -> Self {
        Self {
            t_s: r.t_s,
            s1: r.s1,
            s2: r.s2,
            s3: r.s3,
            lower1: r.lower1,
            lower2: r.lower2,
            lower3: r.lower3,
            upper1: r.upper1,
            upper2: r.upper2,
            upper3: r.upper3,
        }
    }
}

/// `/control/tau`: τ̌ computed and τ applied at one sample.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ControlTau {
    /// Sample time, s.
    pub t_s: f64,
    /// 1 if the trigger fired at this sample.
    pub event: u8,
    /// τ̌X computed, N.
    pub tau_check_x: f64,
    /// τ̌M computed, N m.
    pub tau_check_m: f64,
    /// τ̌N computed, N m.
    pub tau_check_n: f64,
    /// τX applied over [t, t + T_s), N.
    pub tau_x: f64,
    /// τM applied, N m.
    pub tau_m: f64,
    /// τN applied, N m.
    pub tau_n: f64,
}

impl From<&TraceRow> for ControlTau {
    fn from(r: &TraceRow) -> Self {
        Self {
            t_s: r.t_s,
            event: r.event,
            tau_check_x: r.tau_check_x,
            tau_check_m: r.tau_check_m,
            tau_check_n: r.tau_check_n,
            tau_x: r.tau_x,
            tau_m: r.tau_m,
            tau_n: r.tau_n,
        }
    }
}

/// `/trigger/events`: one trigger event (a τ̌ handed to the actuator link).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TriggerEvent {
    /// Sample time, s.
    pub t_s: f64,
    /// Sample index.
    pub sample: u64,
    /// τ̌X sent, N.
    pub tau_check_x: f64,
    /// τ̌M sent, N m.
    pub tau_check_m: f64,
    /// τ̌N sent, N m.
    pub tau_check_n: f64,
    /// Time since the previous event, s (null for the first).
    pub inter_event_s: Option<f64>,
}

/// `/links/sensor`, `/links/actuator`: what became of one offered message.
#[derive(Debug, Clone, Serialize)]
pub struct LinkMessage<'a> {
    /// `sensor` or `actuator`.
    pub link: &'a str,
    /// The sender's sequence number.
    pub id: u64,
    /// `delivered`, `lost`, `dropped` or `unsent`.
    pub fate: &'a str,
    /// Why it was lost or dropped (null otherwise).
    pub cause: Option<&'a str>,
    /// Offered to the modem, s (the message's log time).
    pub offered_s: f64,
    /// Transmission start, s.
    pub tx_start_s: Option<f64>,
    /// Transmission end, s.
    pub tx_end_s: Option<f64>,
    /// Arrival at the receiver's modem, s.
    pub arrive_s: Option<f64>,
    /// Arrival − offer, s.
    pub latency_s: Option<f64>,
    /// Transmission end − start, s.
    pub airtime_s: Option<f64>,
    /// Payload, bytes.
    pub payload_bytes: u64,
    /// Bits on the air.
    pub air_bits: u64,
    /// 1 if transmitted.
    pub sent: u8,
    /// 1 if delivered.
    pub delivered: u8,
    /// 1 if lost on the channel.
    pub lost: u8,
    /// 1 if dropped by the queue.
    pub dropped: u8,
    /// 1 if still queued at the end.
    pub unsent: u8,
}

impl<'a> From<&'a LinkEvent> for LinkMessage<'a> {
    fn from(e: &'a LinkEvent) -> Self {
        let is = |f: &str| u8::from(e.fate == f);
        Self {
            link: &e.link,
            id: e.id,
            fate: &e.fate,
            cause: e.cause.as_deref(),
            offered_s: e.offered_s,
            tx_start_s: e.tx_start_s,
            tx_end_s: e.tx_end_s,
            arrive_s: e.arrive_s,
            latency_s: e.latency_s,
            airtime_s: e.tx_start_s.zip(e.tx_end_s).map(|(s, t)| t - s),
            payload_bytes: e.payload_bytes,
            air_bits: e.air_bits,
            sent: u8::from(e.tx_start_s.is_some()),
            delivered: is("delivered"),
            lost: is("lost"),
            dropped: is("dropped"),
            unsent: is("unsent"),
        }
    }
}

/// A JSON Schema (draft 2020-12) of a flat object: `fields` as (name, JSON type,
/// description).
fn object_schema(title: &str, fields: &[(&str, &str, &str)]) -> Vec<u8> {
    let mut props = serde_json::Map::new();
    for (name, ty, doc) in fields {
        let ty: serde_json::Value = match *ty {
            "number?" => serde_json::json!(["number", "null"]),
            "string?" => serde_json::json!(["string", "null"]),
            other => other.into(),
        };
        props.insert(
            (*name).to_string(),
            serde_json::json!({ "type": ty, "description": doc }),
        );
    }
    let schema = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
    });
    schema.to_string().into_bytes()
}

const AXES: [&str; 3] = ["1", "2", "3"];

/// The schema of [`TrackingErrors`].
pub fn tracking_errors() -> Vec<u8> {
    let mut f: Vec<(String, &str, String)> =
        vec![("t_s".into(), "number", "sample time, s".into())];
    for a in AXES {
        f.push((
            format!("s{a}"),
            "number",
            format!("s{a} = η{a} − η_d{a}, m"),
        ));
    }
    for a in AXES {
        f.push((
            format!("lower{a}"),
            "number",
            format!("−δ1 μ on axis {a}, m"),
        ));
    }
    for a in AXES {
        f.push((
            format!("upper{a}"),
            "number",
            format!("δ2 μ on axis {a}, m"),
        ));
    }
    let fields: Vec<(&str, &str, &str)> = f
        .iter()
        .map(|(n, t, d)| (n.as_str(), *t, d.as_str()))
        .collect();
    object_schema("murmur.TrackingErrors", &fields)
}

/// The schema of [`ControlTau`].
pub fn control_tau() -> Vec<u8> {
    object_schema(
        "murmur.ControlTau",
        &[
            ("t_s", "number", "sample time, s"),
            ("event", "integer", "1 if the trigger fired"),
            ("tau_check_x", "number", "τ̌X computed, N"),
            ("tau_check_m", "number", "τ̌M computed, N m"),
            ("tau_check_n", "number", "τ̌N computed, N m"),
            ("tau_x", "number", "τX applied, N"),
            ("tau_m", "number", "τM applied, N m"),
            ("tau_n", "number", "τN applied, N m"),
        ],
    )
}

/// The schema of [`TriggerEvent`].
pub fn trigger_event() -> Vec<u8> {
    object_schema(
        "murmur.TriggerEvent",
        &[
            ("t_s", "number", "sample time, s"),
            ("sample", "integer", "sample index"),
            ("tau_check_x", "number", "τ̌X sent, N"),
            ("tau_check_m", "number", "τ̌M sent, N m"),
            ("tau_check_n", "number", "τ̌N sent, N m"),
            (
                "inter_event_s",
                "number?",
                "time since the previous event, s",
            ),
        ],
    )
}

/// The schema of [`LinkMessage`].
pub fn link_event() -> Vec<u8> {
    object_schema(
        "murmur.LinkEvent",
        &[
            ("link", "string", "sensor or actuator"),
            ("id", "integer", "the sender's sequence number"),
            ("fate", "string", "delivered, lost, dropped or unsent"),
            (
                "cause",
                "string?",
                "bernoulli, good_state, bad_state, deaf, overflow, replaced",
            ),
            ("offered_s", "number", "offered to the modem, s"),
            ("tx_start_s", "number?", "transmission start, s"),
            ("tx_end_s", "number?", "transmission end, s"),
            ("arrive_s", "number?", "arrival at the receiver's modem, s"),
            ("latency_s", "number?", "arrival − offer, s"),
            ("airtime_s", "number?", "transmission end − start, s"),
            ("payload_bytes", "integer", "payload, bytes"),
            ("air_bits", "integer", "bits on the air"),
            ("sent", "integer", "1 if transmitted"),
            ("delivered", "integer", "1 if delivered"),
            ("lost", "integer", "1 if lost on the channel"),
            ("dropped", "integer", "1 if dropped by the queue"),
            ("unsent", "integer", "1 if still queued at the end"),
        ],
    )
}

/// The schema of `/summary`: `summary.json`'s object (its keys are documented with
/// `murmur_common::trace::Summary`).
pub fn summary() -> Vec<u8> {
    object_schema(
        "murmur.Summary",
        &[
            (
                "status",
                "string",
                "complete, funnel-violation, diverged or incomplete",
            ),
            ("funnel_held", "boolean", "s stayed inside the funnel"),
            ("events", "integer", "trigger events"),
            ("samples", "integer", "samples simulated"),
        ],
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_json_objects_naming_every_field() {
        let row = TrackingErrors {
            t_s: 0.0,
            s1: 1.0,
            s2: 2.0,
            s3: 3.0,
            lower1: -1.0,
            lower2: -1.0,
            lower3: -1.0,
            upper1: 1.0,
            upper2: 1.0,
            upper3: 1.0,
        };
        let msg: serde_json::Value = serde_json::to_value(row).unwrap();
        let schema: serde_json::Value = serde_json::from_slice(&tracking_errors()).unwrap();
        assert_eq!(schema["type"], "object");
        for key in msg.as_object().unwrap().keys() {
            assert!(schema["properties"].get(key).is_some(), "{key}");
        }
        for s in [control_tau(), trigger_event(), link_event(), summary()] {
            let v: serde_json::Value = serde_json::from_slice(&s).unwrap();
            assert!(v["title"].as_str().unwrap().starts_with("murmur."));
        }
    }

    #[test]
    fn link_messages_flag_their_fate() {
        let e = LinkEvent {
            link: "actuator".into(),
            id: 4,
            offered_s: 1.0,
            tx_start_s: Some(1.5),
            tx_end_s: Some(2.0),
            fate: "lost".into(),
            cause: Some("bernoulli".into()),
            arrive_s: None,
            latency_s: None,
            payload_bytes: 41,
            air_bits: 328,
        };
        let m = LinkMessage::from(&e);
        assert_eq!((m.sent, m.lost, m.delivered, m.dropped), (1, 1, 0, 0));
        assert_eq!(m.airtime_s, Some(0.5));
        let v = serde_json::to_value(&m).unwrap();
        let schema: serde_json::Value = serde_json::from_slice(&link_event()).unwrap();
        for key in v.as_object().unwrap().keys() {
            assert!(schema["properties"].get(key).is_some(), "{key}");
        }
    }
}
