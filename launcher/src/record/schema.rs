//! murmur's own messages: the channels that have no well-known Foxglove schema.
//!
//! The poses, transforms and the scene use Foxglove's well-known protobuf schemas
//! (`foxglove.FrameTransform`, `foxglove.PoseInFrame`, `foxglove.SceneUpdate`). The
//! messages below are flat structs, so that a Plot panel reads a field as `/topic.field`,
//! encoded as protobuf with the schema the SDK's `Encode` derive generates (package = the
//! lower-cased struct name); only the one `/summary` message is JSON. Protobuf, not JSON,
//! because formatting some 300,000 floats as JSON text was half of the recording's cost.
//!
//! | topic | schema | one message per |
//! | --- | --- | --- |
//! | `/tracking/errors` | `trackingerrors.TrackingErrors` | trace row: `s1..s3`, `lower1..3` (−δ1μ), `upper1..3` (δ2μ), m |
//! | `/control/tau` | `controltau.ControlTau` | trace row: `tau_check_*` (τ̌ computed), `tau_*` (τ applied), N and N m |
//! | `/trigger/events` | `triggerevent.TriggerEvent` | trigger event: the τ̌ sent, the time since the previous event |
//! | `/links/sensor`, `/links/actuator` | `linkmessage.LinkMessage` | message offered to the link: a row of `links.csv` plus 0/1 flags |
//! | `/summary` | `murmur.Summary` (JSON) | run: `summary.json` |
//!
//! Field names are the columns of `trace.csv` and `links.csv`, with their units. An absent
//! optional field (`inter_event_s` of the first event, `tx_start_s` of a message never
//! sent, …) is a null cell of the CSV.

use murmur_common::trace::{LinkEvent, TraceRow};
use serde::Serialize;

/// `/tracking/errors`: s and the funnel bounds at one sample.
#[derive(Debug, Clone, Copy, Serialize, foxglove::Encode)]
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
#[derive(Debug, Clone, Copy, Serialize, foxglove::Encode)]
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
#[derive(Debug, Clone, Copy, Serialize, foxglove::Encode)]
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
#[derive(Debug, Clone, Serialize, foxglove::Encode)]
pub struct LinkMessage {
    /// `sensor` or `actuator`.
    pub link: String,
    /// The sender's sequence number.
    pub id: u64,
    /// `delivered`, `lost`, `dropped` or `unsent`.
    pub fate: String,
    /// Why it was lost or dropped (null otherwise).
    pub cause: Option<String>,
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
    /// Range between the modems when the last bit left the sender, m (null without a
    /// geometry or a physical layer).
    pub range_m: Option<f64>,
    /// Received level, dB re 1 µPa (null without a physical layer).
    pub rl_db: Option<f64>,
    /// Noise in the band, dB re 1 µPa².
    pub noise_db: Option<f64>,
    /// SINR the loss was drawn against, dB.
    pub sinr_db: Option<f64>,
    /// Probability of loss at that SINR.
    pub per: Option<f64>,
}

impl From<&LinkEvent> for LinkMessage {
    fn from(e: &LinkEvent) -> Self {
        let is = |f: &str| u8::from(e.fate == f);
        Self {
            link: e.link.clone(),
            id: e.id,
            fate: e.fate.clone(),
            cause: e.cause.clone(),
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
            range_m: e.range_m,
            rl_db: e.rl_db,
            noise_db: e.noise_db,
            sinr_db: e.sinr_db,
            per: e.per,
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

/// The schema of `/summary`: `summary.json`'s object (its keys are documented with
/// `murmur_common::trace::Summary`).
pub fn summary() -> Vec<u8> {
    object_schema(
        "murmur.Summary",
        &[
            (
                "status",
                "string",
                "complete, funnel-violation, diverged, incomplete or interrupted",
            ),
            (
                "funnel_held",
                "boolean",
                "the horizon was reached with s inside the funnel (false for every run that stopped early)",
            ),
            (
                "stop",
                "object",
                "a run that stopped before its horizon: t_s (simulated time reached, s) and cause",
            ),
            ("events", "integer", "trigger events"),
            ("samples", "integer", "samples simulated"),
        ],
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use foxglove::Encode;

    #[test]
    fn every_message_has_a_protobuf_schema_and_the_summary_a_json_one() {
        for s in [
            TrackingErrors::get_schema(),
            ControlTau::get_schema(),
            TriggerEvent::get_schema(),
            LinkMessage::get_schema(),
        ] {
            let s = s.unwrap();
            assert_eq!(s.encoding, "protobuf", "{}", s.name);
            assert!(!s.data.is_empty());
        }
        let v: serde_json::Value = serde_json::from_slice(&summary()).unwrap();
        assert_eq!(v["title"], "murmur.Summary");
        assert_eq!(v["type"], "object");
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
            ..Default::default()
        };
        let m = LinkMessage::from(&e);
        assert_eq!((m.sent, m.lost, m.delivered, m.dropped), (1, 1, 0, 0));
        assert_eq!(m.airtime_s, Some(0.5));
        assert_eq!(m.cause.as_deref(), Some("bernoulli"));
    }
}
