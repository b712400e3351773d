//! # murmur-launcher
//!
//! Runs murmur experiments: [`inprocess`] composes the plant and the controller in one
//! process; [`output`] writes a run's folder; [`report`] prints it against the paper;
//! [`plot`] draws a run's or a sweep's figures.

pub mod assemble;
pub mod inprocess;
pub mod output;
pub mod plot;
pub mod report;
