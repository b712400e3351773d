//! `murmur-controller --fleet-vehicle K`: vehicle K's controller of a fleet in its own
//! process (see [`murmur_common::wire::FleetControl`]).
//!
//! The node declares the queryable [`murmur_common::keys::Keys::fleet_controller`] and answers each step of the
//! station, which holds the fleet's medium: it hands the reports the medium delivered to
//! its [`ControllerEndpoint`] (which holds no channel model), processes every sample before
//! the station's bound and answers with the packets it offered and its own bound. The last
//! steps (`finish`) make it write `controller.csv` and `controller.json` into `--out` and
//! send its rows back, 200 an answer. A query without a payload is the station's probe
//! before the run. No step within `--peer-timeout` ends it with its outputs written and
//! exit code 2.

use crate::endpoint::{ControllerEndpoint, ControllerStop};
use crate::node::{ControllerArgs, Exit, NodeError};
use murmur_common::cosim::Offer;
use murmur_common::keys::Role;
use murmur_common::net::steps::{self, Answer, Served};
use murmur_common::net::{self, NetError};
use murmur_common::time::SimTime;
use murmur_common::wire::{
    self, Downlink, FleetControl, FleetControlled, FleetControllerFinished, LinkPayload, Uplink,
};
use std::path::Path;

/// Runs vehicle `vehicle`'s controller to the station's last step and writes its outputs.
pub fn run(args: &ControllerArgs, vehicle: usize) -> Result<Exit, NodeError> {
    let steps::FleetNode {
        member,
        out,
        keys,
        session,
    } = steps::open_fleet_node(&args.node, Role::Controller, vehicle)?;
    let mut ctl = ControllerEndpoint::new(&member)?;
    let key = keys.fleet_controller(vehicle);
    let timeout = args.node.peer_timeout();
    // The report, once the outputs are written (the last steps fetch the rows in parts).
    let mut report_json: Option<String> = None;
    let mut offers: Vec<Offer<Downlink>> = Vec::new();
    let served = steps::serve_steps(&session, &key, timeout, |step: FleetControl| {
        for f in &step.reports {
            match Uplink::decode_frame(f) {
                Ok(d) => ctl.deliver(d),
                Err(e) => {
                    tracing::warn!(vehicle, error = %e, "a report frame that does not decode, dropped")
                }
            }
        }
        if let Some(why) = &step.abort {
            ctl.abort(why);
        }
        if step.finish {
            if report_json.is_none() {
                let r = serde_json::to_string(&write_outputs(&out, &ctl)?).map_err(|e| {
                    NetError::Protocol(format!("the controller's report as JSON: {e}"))
                })?;
                report_json = Some(r);
            }
            let report_json = report_json.clone().unwrap_or_default();
            return Ok(steps::rows_answer(
                ctl.rows(),
                step.rows_from,
                |first_row, total_rows, rows| FleetControllerFinished {
                    first_row,
                    total_rows,
                    rows,
                    report_json,
                },
            )?);
        }
        let offers_before = match step.after_plant {
            Some(rows) => {
                ctl.finish_after_plant(rows, &mut offers);
                SimTime::MAX
            }
            None if step.abort.is_some() => SimTime::MAX,
            None => {
                ctl.advance(SimTime::from_nanos(step.known_before_ns), &mut offers)
                    .offers_before
            }
        };
        let mut packets = Vec::with_capacity(offers.len());
        for o in offers.drain(..) {
            let mut buf = Vec::new();
            Downlink::encode_frame(&o.as_frame(), &mut buf).map_err(NetError::from)?;
            packets.push(buf);
        }
        let answer = FleetControlled {
            offers_before_ns: offers_before.as_nanos(),
            packets,
            stopped: ctl.stop().is_some(),
            failed: matches!(ctl.stop(), Some(ControllerStop::Failed(_))),
        };
        Ok::<_, NodeError>(Answer::Reply(
            wire::encode(&answer).map_err(NetError::from)?,
        ))
    })?;
    match served {
        Served::Complete => Ok(Exit::Complete),
        Served::Lost(why) => {
            ctl.abort(&why);
            write_outputs(&out, &ctl)?;
            Ok(Exit::PeerLost(why))
        }
    }
}

/// `controller.csv` and `controller.json` in `out`; the report.
fn write_outputs(
    out: &Path,
    ctl: &ControllerEndpoint,
) -> Result<murmur_common::report::SideReport, NodeError> {
    let report = ctl.report(None);
    net::write_csv(&out.join("controller.csv"), ctl.rows())?;
    net::write_json(&out.join("controller.json"), &report)?;
    Ok(report)
}
