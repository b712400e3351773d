//! # murmur-common
//!
//! What the plant, the controller and the launcher share: the REMUS 100 parameters
//! ([`params`]), frames and kinematics ([`math`]), the vehicle state ([`state`]), the
//! simulation clock ([`time`]), the scenario configuration ([`config`]), the funnel
//! ([`funnel`]), the reference trajectories ([`mod@reference`]), the trace and summary records
//! ([`trace`]), the acoustic channel model ([`channel`]), the co-simulation time rules
//! ([`cosim`]), the wire codec ([`wire`]) and the Zenoh key expressions ([`keys`]); with
//! the `net` feature, the nodes' Zenoh layer (`net`) and their opt-in telemetry
//! (`telemetry`).

pub mod actuators;
pub mod channel;
pub mod config;
pub mod controller_model;
pub mod cosim;
pub mod environment;
pub mod feasibility;
pub mod funnel;
pub mod keys;
pub mod math;
#[cfg(feature = "net")]
pub mod net;
pub mod packet;
pub mod params;
pub mod reference;
pub mod report;
pub mod state;
#[cfg(feature = "net")]
pub mod telemetry;
pub mod time;
pub mod trace;
pub mod trigger;
pub mod wire;

pub use state::{Actuation, VehicleState};
pub use time::SimTime;
