//! # murmur-launcher
//!
//! Runs murmur experiments: [`inprocess`] composes the plant and the controller in one
//! process; [`network`] runs them as two processes over Zenoh; [`assemble`] joins the two
//! sides' results; [`output`] writes a run's folder; [`report`] prints it against the
//! paper; [`bench`](mod@bench) times both modes side by side, against the Zenoh
//! [`floor`];
//! [`budget`](mod@budget) tabulates each modem preset's link budget against range;
//! [`plot`] draws a run's or a sweep's figures; [`experiments`] runs many (bandwidth per rule,
//! sweeps, delay frontiers); [`provenance`] records what made each output folder;
//! [`record`] writes `run.mcap`, serves the live view and replays a recording (Foxglove).
//! [`signals`] turns Ctrl-C into a run that stops at the current sample and keeps its data.

pub mod assemble;
pub mod bench;
pub mod budget;
pub mod capacity;
pub mod experiments;
pub mod fleet_net;
pub mod fleet_plan;
pub mod fleet_run;
pub mod floor;
pub mod inprocess;
pub mod network;
pub mod output;
pub mod plot;
pub mod provenance;
pub mod record;
pub mod report;
pub mod secure;
pub mod signals;
pub mod stream;
