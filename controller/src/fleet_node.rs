//! `murmur-controller --fleet-vehicle K`: vehicle K's controller of a fleet in its own
//! process (see [`murmur_common::wire::FleetControl`]).
//!
//! The node declares the queryable [`Keys::fleet_controller`] and answers each step of the
//! station, which holds the fleet's medium: it hands the reports the medium delivered to
//! its [`ControllerEndpoint`] (which holds no channel model), processes every sample before
//! the station's bound and answers with the packets it offered and its own bound. The last
//! steps (`finish`) make it write `controller.csv` and `controller.json` into `--out` and
//! send its rows back, 200 an answer. A query without a payload is the station's probe
//! before the run. No step within `--peer-timeout` ends it with its outputs written and
//! exit code 2.

use crate::endpoint::{ControllerEndpoint, ControllerStop, EndpointError};
use crate::node::{ControllerArgs, Exit, NodeError};
use murmur_common::cosim::Offer;
use murmur_common::keys::{Keys, Role};
use murmur_common::net::{self, zenoh_err, NetError};
use murmur_common::time::SimTime;
use murmur_common::wire::{
    self, Downlink, FleetControl, FleetControlled, FleetControllerFinished, LinkPayload, Uplink,
    FLEET_ROWS_PER_ANSWER,
};
use std::path::Path;
use zenoh::Wait;

/// Runs vehicle `vehicle`'s controller to the station's last step and writes its outputs.
pub fn run(args: &ControllerArgs, vehicle: usize) -> Result<Exit, NodeError> {
    let loaded = net::load_scenario(&args.node)?;
    let out = args.node.out_dir(Role::Controller);
    std::fs::create_dir_all(&out).map_err(|source| NodeError::OutDir {
        path: out.display().to_string(),
        source,
    })?;
    let member = loaded
        .scenario
        .fleet_member(vehicle)
        .map_err(|e| EndpointError::Scenario(format!("--fleet-vehicle {vehicle}: {e}")))?;
    let mut ctl = ControllerEndpoint::new(&member)?;
    let keys = Keys::new(args.node.run_id.as_str()).map_err(NetError::from)?;
    let session = zenoh::open(net::zenoh_config(&args.node)?)
        .wait()
        .map_err(zenoh_err("opening the Zenoh session"))?;
    let key = keys.fleet_controller(vehicle);
    let queryable = session
        .declare_queryable(key.as_str())
        .wait()
        .map_err(zenoh_err("declaring the fleet controller queryable"))?;
    let timeout = args.node.peer_timeout();
    let mut finished_report: Option<String> = None;
    let mut offers: Vec<Offer<Downlink>> = Vec::new();
    loop {
        let query = match queryable.recv_timeout(timeout) {
            Ok(Some(q)) => q,
            Ok(None) | Err(_) => {
                ctl.abort("the station did not step within --peer-timeout");
                write_outputs(&out, &ctl)?;
                return Ok(Exit::PeerLost(format!(
                    "the station did not step within {} s",
                    timeout.as_secs_f64()
                )));
            }
        };
        let bytes = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        if bytes.is_empty() {
            query
                .reply(key.as_str(), Vec::<u8>::new())
                .wait()
                .map_err(zenoh_err("answering the station's probe"))?;
            continue;
        }
        let step: FleetControl = match wire::decode(&bytes) {
            Ok(s) => s,
            Err(e) => {
                let _ = query.reply_err(e.to_string()).wait();
                continue;
            }
        };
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
            let report = match &finished_report {
                Some(r) => r.clone(),
                None => {
                    let r = serde_json::to_string(&write_outputs(&out, &ctl)?).map_err(|e| {
                        NetError::Protocol(format!("the controller's report as JSON: {e}"))
                    })?;
                    finished_report = Some(r.clone());
                    r
                }
            };
            let rows = ctl.rows();
            let from = (step.rows_from as usize).min(rows.len());
            let to = (from + FLEET_ROWS_PER_ANSWER).min(rows.len());
            let answer = FleetControllerFinished {
                first_row: from as u64,
                total_rows: rows.len() as u64,
                rows: rows[from..to].to_vec(),
                report_json: report,
            };
            query
                .reply(key.as_str(), wire::encode(&answer).map_err(NetError::from)?)
                .wait()
                .map_err(zenoh_err("answering the station's last step"))?;
            // `rows_from` past the rows is the station's goodbye: every part has arrived.
            if step.rows_from >= rows.len() as u64 && step.rows_from == u64::MAX {
                drop(query);
                // Closing the session sends what its queues hold before the process ends.
                let _ = session.close().wait();
                return Ok(Exit::Complete);
            }
            continue;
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
        query
            .reply(key.as_str(), wire::encode(&answer).map_err(NetError::from)?)
            .wait()
            .map_err(zenoh_err("answering the station's step"))?;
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
