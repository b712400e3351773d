//! `murmur-plant --fleet-vehicle K`: vehicle K of a fleet in its own process, its modem on
//! the station's medium (see [`murmur_common::wire::FleetStep`]).
//!
//! The node declares the queryable [`murmur_common::keys::Keys::fleet_step`] and answers each step of the
//! station: it takes the commands the station announced from its actuator key
//! ([`murmur_common::keys::Keys::fleet_actuator`]) and hands them to its [`PlantEndpoint`] (built with
//! [`PlantEndpoint::new_external`]: it holds no channel model), advances it as far as the
//! station's bound allows, publishes the reports it offered on its sensor key
//! ([`murmur_common::keys::Keys::fleet_sensor`]) and answers with their number and its own bound. The
//! last step (`finish`) makes it write `plant.csv` (its rows) and `plant.json` (its report)
//! into `--out`, and end. A query without a payload is the station's probe before the run,
//! answered with an empty reply. No step within `--peer-timeout` ends it with its outputs
//! written and exit code 2.

use crate::endpoint::{PlantEndpoint, PlantStop};
use crate::node::{Exit, NodeError, PlantArgs};
use murmur_common::cosim::Offer;
use murmur_common::keys::Role;
use murmur_common::net::steps::{self, Answer, Served};
use murmur_common::net::{self, zenoh_err, NetError};
use murmur_common::time::SimTime;
use murmur_common::wire::{
    self, Downlink, FleetFinished, FleetStep, FleetStepped, LinkPayload, Uplink,
};
use std::path::Path;
use zenoh::Wait;

/// Runs vehicle `vehicle`'s plant to the station's last step and writes its outputs.
pub fn run(args: &PlantArgs, vehicle: usize) -> Result<Exit, NodeError> {
    let steps::FleetNode {
        member,
        out,
        keys,
        session,
    } = steps::open_fleet_node(&args.node, Role::Plant, vehicle)?;
    let mut plant = PlantEndpoint::new_external(&member)?;
    let key = keys.fleet_step(vehicle);
    // Room for every command of a round (a packet a slot: a few a round).
    let commands = session
        .declare_subscriber(keys.fleet_actuator(vehicle))
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .wait()
        .map_err(zenoh_err("subscribing to the vehicle's actuator key"))?;
    let sensor = net::declare_publisher(&session, keys.fleet_sensor(vehicle))?;
    tracing::info!(vehicle, key = %key, "fleet plant ready");
    let timeout = args.node.peer_timeout();
    // The report, once the outputs are written (the last steps fetch the rows in parts).
    let mut report_json: Option<String> = None;
    let served = steps::serve_steps(&session, &key, timeout, |step: FleetStep| {
        if let Some(why) = &step.abort {
            plant.abort(why);
        }
        for _ in 0..step.commands {
            let Ok(Some(sample)) = commands.recv_timeout(timeout) else {
                return Ok(Answer::Lost(format!(
                    "the station announced {} command frames that did not arrive within {} s",
                    step.commands,
                    timeout.as_secs_f64()
                )));
            };
            match Downlink::decode_frame(&sample.payload().to_bytes()) {
                Ok(d) => plant.deliver_command(d),
                Err(e) => {
                    tracing::warn!(vehicle, error = %e, "a command frame that does not decode, dropped")
                }
            }
        }
        if step.finish {
            if report_json.is_none() {
                let r = serde_json::to_string(&write_outputs(&out, &mut plant)?)
                    .map_err(|e| NetError::Protocol(format!("the plant's report as JSON: {e}")))?;
                report_json = Some(r);
            }
            let report_json = report_json.clone().unwrap_or_default();
            return Ok(steps::rows_answer(
                plant.rows(),
                step.rows_from,
                |first_row, total_rows, rows| FleetFinished {
                    first_row,
                    total_rows,
                    rows,
                    report_json,
                },
            )?);
        }
        plant.set_commands_known_before(SimTime::from_nanos(step.known_before_ns));
        plant.advance(&mut Vec::new());
        let mut offers: Vec<Offer<Uplink>> = Vec::new();
        plant.take_offers(&mut offers);
        let (n, mut buf) = (offers.len(), Vec::new());
        for o in offers {
            Uplink::encode_frame(&o.as_frame(), &mut buf).map_err(NetError::from)?;
            sensor
                .put(buf.clone())
                .wait()
                .map_err(zenoh_err("publishing a report"))?;
        }
        let answer = FleetStepped {
            offers_before_ns: plant.offers_before().as_nanos(),
            reports: n as u32,
            stopped: plant.stop().is_some(),
            at_horizon: plant.stop() == Some(&PlantStop::Horizon),
            rows_recorded: plant.rows_recorded(),
            simulated_ns: plant.simulated().as_nanos(),
        };
        Ok::<_, NodeError>(Answer::Reply(
            wire::encode(&answer).map_err(NetError::from)?,
        ))
    })?;
    match served {
        Served::Complete => Ok(Exit::Complete),
        Served::Lost(why) => {
            plant.abort(&why);
            write_outputs(&out, &mut plant)?;
            Ok(Exit::PeerLost(why))
        }
    }
}

/// `plant.csv` and `plant.json` (the endpoint's report, its links closed) in `out`; the
/// report.
fn write_outputs(
    out: &Path,
    plant: &mut PlantEndpoint,
) -> Result<murmur_common::report::SideReport, NodeError> {
    let report = plant.report(None);
    net::write_csv(&out.join("plant.csv"), plant.rows())?;
    net::write_json(&out.join("plant.json"), &report)?;
    Ok(report)
}
