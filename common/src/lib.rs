//! # murmur-common
//!
//! What the plant, the controller and the launcher share: the REMUS 100 parameters
//! ([`params`]), frames and kinematics ([`math`]), the simulation clock ([`time`]), the
//! scenario configuration ([`config`]), the reference trajectories ([`reference`]) and
//! the trace and summary records ([`trace`]).

pub mod channel;
pub mod config;
pub mod math;
pub mod params;
pub mod reference;
pub mod state;
pub mod time;
pub mod trace;

pub use state::{Actuation, VehicleState};
pub use time::SimTime;
