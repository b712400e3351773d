//! The channels of a run, on one Foxglove context: the same for `run.mcap`, the live view
//! and (by construction) a replay.
//!
//! [`Topics::row`] logs one trace row, [`Topics::link`] one link event and
//! [`Topics::summary`] the summary, each with **log time = simulation time** in ns
//! (sample k at k·T_s; a link event at its offer; the summary at the end of the simulated
//! time). Poses are converted to Foxglove's ENU/FLU frames by [`super::frames`].

use super::frames::{orientation_enu_flu, position_enu, zeta_along};
use super::schema::{self, ControlTau, LinkMessage, TrackingErrors, TriggerEvent};
use super::RecordError;
use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, LinePrimitive, Point3, Pose, PoseInFrame, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use foxglove::{Context, Encode, PartialMetadata, RawChannel, Schema};
use murmur_common::config::Scenario;
use murmur_common::reference::Reference;
use murmur_common::time::SimTime;
use murmur_common::trace::{LinkEvent, Summary, TraceRow};
use std::sync::Arc;

/// The world frame: ENU, origin at murmur's NED origin.
pub const WORLD: &str = "world";
/// The vehicle's body frame: FLU, origin at the centre of buoyancy.
pub const VEHICLE: &str = "vehicle";

/// Every topic a recording holds, in a stable order.
pub const TOPICS: [&str; 10] = [
    "/tf",
    "/vehicle/pose",
    "/reference/pose",
    "/scene",
    "/tracking/errors",
    "/control/tau",
    "/trigger/events",
    "/links/sensor",
    "/links/actuator",
    "/summary",
];

/// REMUS 100: length overall, m.
pub const VEHICLE_LENGTH_M: f64 = 1.6;
/// REMUS 100: hull diameter, m.
pub const VEHICLE_DIAMETER_M: f64 = 0.19;

/// How often the scene (vehicle body and reference path) is logged again, ns of
/// simulation time, so that a viewer that seeks or joins late still draws it.
pub const SCENE_PERIOD_NS: u64 = 1_000_000_000;

/// Points of the reference path line per second of simulation.
pub const PATH_POINTS_PER_S: f64 = 10.0;

/// The most points of the reference path line (a run longer than 200 s gets a coarser
/// line): the scene is logged again every [`scene_period_ns`], so its size multiplies.
pub const MAX_PATH_POINTS: usize = 2_000;

/// Scenes a recording holds at most, about (a run longer than this many
/// [`SCENE_PERIOD_NS`] logs its scene less often).
pub const MAX_SCENES: u64 = 600;

/// How often the scene is logged again in a run of `horizon_s`: every
/// [`SCENE_PERIOD_NS`], or every `horizon / MAX_SCENES` in a long run, so that a long
/// recording does not grow by a path line per simulated second.
pub fn scene_period_ns(horizon_s: f64) -> u64 {
    let horizon_ns = (horizon_s.max(0.0) * 1e9).min(u64::MAX as f64) as u64;
    SCENE_PERIOD_NS.max(horizon_ns / MAX_SCENES)
}

/// The run's channels on one context, and the state of the messages that depend on the
/// previous ones (inter-event times, the next scene).
pub struct Topics {
    out: Out,
    reference: Reference,
    path: Vec<Point3>,
    sample_ns: u64,
    scene_period_ns: u64,
    next_scene_ns: u64,
    last_event: Option<f64>,
    buf: Vec<u8>,
    /// The vehicle's body frame ([`VEHICLE`], or `vehicle-K` in a fleet's recording).
    frame: String,
}

/// The channels' indices, in [`TOPICS`] order.
#[derive(Debug, Clone, Copy)]
enum Topic {
    Tf = 0,
    VehiclePose,
    ReferencePose,
    Scene,
    Errors,
    Tau,
    Trigger,
    Sensor,
    Actuator,
    Summary,
}

/// Where the messages go: the SDK's channels on a context (the live view, and whatever
/// sink the context has), or straight into an MCAP file (the recording).
///
/// The recording writes with the `mcap` crate's writer, the one the SDK's own MCAP sink
/// wraps, with the schemas and the encoders of the SDK's types: the same channels,
/// schemas and bytes, without the SDK's per-message sink dispatch (a lock-free load of the
/// sink set, a small-vector of sinks, a channel-map lookup and a mutex), which was a
/// third of the recording's cost.
enum Out {
    Sdk(Vec<Arc<RawChannel>>),
    Mcap(Box<McapOut>),
}

/// An MCAP file being written, with its channel ids and sequence numbers in [`TOPICS`]
/// order.
pub struct McapOut {
    /// The writer.
    pub writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    ids: Vec<u16>,
    seq: Vec<u32>,
    /// The first write error, if any (the messages after it are dropped).
    pub error: Option<mcap::McapError>,
}

/// The schema and message encoding of each topic, in [`TOPICS`] order.
fn schemas() -> Vec<(Option<Schema>, String)> {
    fn of<T: Encode>() -> (Option<Schema>, String) {
        (T::get_schema(), T::get_message_encoding())
    }
    vec![
        of::<FrameTransform>(),
        of::<PoseInFrame>(),
        of::<PoseInFrame>(),
        of::<SceneUpdate>(),
        of::<TrackingErrors>(),
        of::<ControlTau>(),
        of::<TriggerEvent>(),
        of::<LinkMessage>(),
        of::<LinkMessage>(),
        (
            Some(Schema::new(
                "murmur.Summary",
                "jsonschema",
                schema::summary(),
            )),
            "json".to_string(),
        ),
    ]
}

/// Simulation time in ns as a Foxglove timestamp.
pub fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// Seconds of simulation time as ns (rounded, clamped at 0).
pub fn secs_to_ns(t_s: f64) -> u64 {
    SimTime::from_secs_f64(t_s.max(0.0)).map_or(0, |t| t.as_nanos())
}

fn pose(eta: [f64; 3], zeta: [f64; 3]) -> Pose {
    let p = position_enu(eta);
    let q = orientation_enu_flu(zeta);
    Pose {
        position: Some(Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        }),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

impl Topics {
    /// Declares the channels of a run of `scenario` on `ctx`.
    pub fn new(ctx: &Arc<Context>, scenario: &Scenario) -> Result<Self, RecordError> {
        let mut channels = Vec::with_capacity(TOPICS.len());
        for (topic, (schema, encoding)) in TOPICS.iter().zip(schemas()) {
            let mut b = ctx.channel_builder(*topic).message_encoding(encoding);
            if let Some(schema) = schema {
                b = b.schema(schema);
            }
            channels.push(b.build_raw().map_err(|e| RecordError::Channel {
                topic: topic.to_string(),
                reason: e.to_string(),
            })?);
        }
        Ok(Self::with_out(Out::Sdk(channels), scenario))
    }

    /// Declares the channels of a run of `scenario` in the MCAP file `writer` writes.
    pub fn mcap(
        writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
        scenario: &Scenario,
    ) -> Result<Self, RecordError> {
        Self::mcap_vehicle(writer, scenario, None)
    }

    /// [`mcap`](Self::mcap) for vehicle `K` of a fleet (`Some(K)`): every topic under
    /// `/vehicle-K` (`/vehicle-K/tf`, `/vehicle-K/vehicle/pose`, …) and its body frame
    /// `vehicle-K`, so that one file holds every vehicle of the fleet.
    pub fn mcap_vehicle(
        mut writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
        scenario: &Scenario,
        vehicle: Option<usize>,
    ) -> Result<Self, RecordError> {
        let prefix = vehicle.map_or(String::new(), |k| format!("/vehicle-{k}"));
        let mut ids = Vec::with_capacity(TOPICS.len());
        let none = std::collections::BTreeMap::new();
        for (topic, (schema, encoding)) in TOPICS.iter().zip(schemas()) {
            let topic = &format!("{prefix}{topic}");
            let channel = |e: mcap::McapError| RecordError::Channel {
                topic: topic.to_string(),
                reason: e.to_string(),
            };
            let schema_id = match schema {
                Some(s) => writer
                    .add_schema(&s.name, &s.encoding, &s.data)
                    .map_err(channel)?,
                None => 0,
            };
            ids.push(
                writer
                    .add_channel(schema_id, topic.as_str(), &encoding, &none)
                    .map_err(channel)?,
            );
        }
        let out = McapOut {
            writer,
            seq: vec![0; ids.len()],
            ids,
            error: None,
        };
        let mut t = Self::with_out(Out::Mcap(Box::new(out)), scenario);
        if let Some(k) = vehicle {
            t.frame = format!("{VEHICLE}-{k}");
        }
        Ok(t)
    }

    /// The MCAP file, if this writes one.
    pub fn into_mcap(self) -> Option<Box<McapOut>> {
        match self.out {
            Out::Mcap(m) => Some(m),
            Out::Sdk(_) => None,
        }
    }

    fn with_out(out: Out, scenario: &Scenario) -> Self {
        let horizon = scenario.time.horizon_s.max(0.0);
        let n = ((horizon * PATH_POINTS_PER_S).ceil() as usize).clamp(1, MAX_PATH_POINTS);
        let path = (0..=n)
            .map(|i| {
                let t = horizon * i as f64 / n as f64;
                let p = position_enu(scenario.reference.at(t).eta_d.into());
                Point3 {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                }
            })
            .collect();
        Self {
            out,
            reference: scenario.reference.clone(),
            path,
            sample_ns: scenario.time.sample().as_nanos(),
            scene_period_ns: scene_period_ns(scenario.time.horizon_s),
            next_scene_ns: 0,
            last_event: None,
            buf: Vec::with_capacity(1024),
            frame: VEHICLE.into(),
        }
    }

    /// Logs the bytes in `self.buf` on `topic` at `ns`.
    fn emit(&mut self, topic: Topic, ns: u64) {
        let i = topic as usize;
        match &mut self.out {
            Out::Sdk(channels) => {
                channels[i].log_with_meta(&self.buf, PartialMetadata::with_log_time(ns));
            }
            Out::Mcap(m) => {
                if m.error.is_some() {
                    return;
                }
                let sequence = m.seq[i];
                m.seq[i] = sequence.wrapping_add(1);
                let header = mcap::records::MessageHeader {
                    channel_id: m.ids[i],
                    sequence,
                    log_time: ns,
                    publish_time: ns,
                };
                if let Err(e) = m.writer.write_to_known_channel(&header, &self.buf) {
                    m.error = Some(e);
                }
            }
        }
    }

    /// Encodes `msg` with the SDK's encoder and logs it on `topic` at `ns`.
    fn log<T: Encode>(&mut self, topic: Topic, msg: &T, ns: u64) {
        self.buf.clear();
        // Encoding into a growing Vec cannot run out of room, the encoders' only error.
        if msg.encode(&mut self.buf).is_ok() {
            self.emit(topic, ns);
        }
    }

    /// The simulation time of sample `k`, ns.
    pub fn sample_ns(&self, k: u64) -> u64 {
        k.saturating_mul(self.sample_ns)
    }

    fn log_json<T: serde::Serialize>(&mut self, msg: &T, ns: u64) {
        self.buf.clear();
        // Serialising the summary (plain numbers, strings and options) cannot fail.
        if serde_json::to_writer(&mut self.buf, msg).is_ok() {
            self.emit(Topic::Summary, ns);
        }
    }

    /// Logs trace row `k`: `/tf`, both poses, `/tracking/errors`, `/control/tau`, an event on
    /// `/trigger/events` if the trigger fired, and `/scene` when due.
    pub fn row(&mut self, k: u64, r: &TraceRow) {
        let ns = self.sample_ns(k);
        let stamp = Some(timestamp(ns));
        if ns >= self.next_scene_ns {
            self.scene_at(ns);
            self.next_scene_ns = ns.saturating_add(self.scene_period_ns);
        }
        let vehicle = pose([r.x, r.y, r.z], [r.phi, r.theta, r.psi]);
        self.log(
            Topic::Tf,
            &FrameTransform {
                timestamp: stamp,
                parent_frame_id: WORLD.into(),
                child_frame_id: self.frame.clone(),
                translation: vehicle.position,
                rotation: vehicle.orientation,
            },
            ns,
        );
        self.log(
            Topic::VehiclePose,
            &PoseInFrame {
                timestamp: stamp,
                frame_id: WORLD.into(),
                pose: Some(vehicle),
            },
            ns,
        );
        let rp = self.reference.at(r.t_s);
        self.log(
            Topic::ReferencePose,
            &PoseInFrame {
                timestamp: stamp,
                frame_id: WORLD.into(),
                pose: Some(pose([r.x_d, r.y_d, r.z_d], zeta_along(rp.eta_d_dot))),
            },
            ns,
        );
        self.log(Topic::Errors, &TrackingErrors::from(r), ns);
        self.log(Topic::Tau, &ControlTau::from(r), ns);
        self.event(k, r);
    }

    /// Logs the trigger event of row `k` on `/trigger/events`, if the trigger fired
    /// there (what [`row`](Self::row) logs of a row that `--trace-every` leaves out).
    pub fn event(&mut self, k: u64, r: &TraceRow) {
        let ns = self.sample_ns(k);
        if r.event != 0 {
            let ev = TriggerEvent {
                t_s: r.t_s,
                sample: k,
                tau_check_x: r.tau_check_x,
                tau_check_m: r.tau_check_m,
                tau_check_n: r.tau_check_n,
                inter_event_s: self.last_event.map(|t| r.t_s - t),
            };
            self.last_event = Some(r.t_s);
            self.log(Topic::Trigger, &ev, ns);
        }
    }

    /// Logs one link event on `/links/<link>`, at its offer time.
    pub fn link(&mut self, e: &LinkEvent) {
        let topic = if e.link == "sensor" {
            Topic::Sensor
        } else {
            Topic::Actuator
        };
        self.log(topic, &LinkMessage::from(e), secs_to_ns(e.offered_s));
    }

    /// Logs the summary on `/summary`, at the end of the simulated time.
    pub fn summary(&mut self, s: &Summary) {
        self.log_json(s, secs_to_ns(s.simulated_s));
    }

    /// Logs the scene at `ns`: the vehicle's hull (a 1.6 m × 0.19 m capsule along body x,
    /// frame-locked to `vehicle`) and the reference path (a line in `world`).
    pub fn scene_at(&mut self, ns: u64) {
        let stamp = Some(timestamp(ns));
        let r = VEHICLE_DIAMETER_M / 2.0;
        let body = VEHICLE_LENGTH_M - VEHICLE_DIAMETER_M;
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let hull = color(0.95, 0.75, 0.1, 1.0);
        let at = |x: f64, q: Quaternion| {
            Some(Pose {
                position: Some(Vector3 { x, y: 0.0, z: 0.0 }),
                orientation: Some(q),
            })
        };
        let identity = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        };
        // A cylinder's axis is its z: turn it 90° about y onto body x.
        let along_x = Quaternion {
            x: 0.0,
            y: h,
            z: 0.0,
            w: h,
        };
        let sphere = |x: f64| SpherePrimitive {
            pose: at(x, identity),
            size: Some(Vector3 {
                x: 2.0 * r,
                y: 2.0 * r,
                z: 2.0 * r,
            }),
            color: hull,
        };
        let vehicle = SceneEntity {
            timestamp: stamp,
            frame_id: self.frame.clone(),
            id: self.frame.clone(),
            frame_locked: true,
            cylinders: vec![CylinderPrimitive {
                pose: at(0.0, along_x),
                size: Some(Vector3 {
                    x: 2.0 * r,
                    y: 2.0 * r,
                    z: body,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: hull,
            }],
            spheres: vec![sphere(body / 2.0), sphere(-body / 2.0)],
            ..Default::default()
        };
        let path = SceneEntity {
            timestamp: stamp,
            frame_id: WORLD.into(),
            id: if self.frame == VEHICLE {
                "reference_path".into()
            } else {
                format!("{}/reference_path", self.frame)
            },
            lines: vec![LinePrimitive {
                r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
                pose: at(0.0, identity),
                thickness: 0.15,
                scale_invariant: false,
                points: self.path.clone(),
                color: color(0.2, 0.6, 1.0, 0.9),
                ..Default::default()
            }],
            ..Default::default()
        };
        self.log(
            Topic::Scene,
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![vehicle, path],
            },
            ns,
        );
    }
}
