//! # murmur-launcher
//!
//! Runs murmur experiments: [`inprocess`] composes the plant and the controller in one
//! process; [`output`] writes a run's folder; [`report`] prints it against the paper;
//! [`experiments`] runs many (bandwidth per rule, sweeps, delay frontiers).

pub mod assemble;
pub mod experiments;
pub mod inprocess;
pub mod output;
pub mod report;
