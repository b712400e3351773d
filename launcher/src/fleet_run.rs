//! A fleet on one water, in one process (issue 19): N plant endpoints and N controller
//! endpoints, every link message of all of them through one
//! [`FleetMedium`], where its fate is decided once.
//!
//! **The water and its MAC** are the scenario's [`Scenario::fleet_layout`]: under TDMA
//! vehicle k is modem 2k, its controller's station modem 2k + 1, one slot each per cycle,
//! and each member given its two slots as its own `[medium.mac]`, so its controller plans
//! and its vehicle reports at its slots (under polling its exchange, under ALOHA its own
//! pair's cycle at a drawn phase, given the same way). The member's own links are not used: its plant endpoint
//! hands its reports to the medium ([`PlantEndpoint::new_external`]) and its controller
//! offers to its station modem, and holds no channel model.
//!
//! **Conservative time.** Each round the plants advance as far as the commands known allow
//! ([`FleetMedium::known_before`] at their modems), their reports go to the medium, the
//! medium advances to the earliest promise of every modem, the controllers advance over
//! the reports known at their modems, and their packets go to the medium. The fates do not
//! depend on the rounds (the medium's own guarantee), so the run is deterministic.

use crate::assemble::Run;
use anyhow::{bail, Context, Result};
use murmur_common::channel::fleet::{
    Delivery as MediumDelivery, DeliveryFate, Destination, FleetMedium, Report,
};
use murmur_common::config::fleet_layout::FleetModems;
use murmur_common::config::{LinkId, Scenario};
use murmur_common::cosim::{Delivery, Offer};
use murmur_common::time::SimTime;
use murmur_common::trace::{LinkEvent, Summary};
use murmur_common::wire::{Downlink, LinkPayload, Uplink};
use murmur_controller::endpoint::{ControllerEndpoint, ControllerStop};
use murmur_plant::endpoint::{PlantEndpoint, PlantStop};
use serde::Serialize;
use std::collections::BTreeMap;

/// The fleet's layout on its water ([`Scenario::fleet_layout`]).
pub type Layout = murmur_common::config::fleet_layout::FleetLayout;

/// The layout of a validated fleet scenario `s` under its `fleet.mac`
/// ([`Scenario::fleet_layout`]).
///
/// # Errors
/// Its refusal, naming the field.
pub fn layout(s: &Scenario) -> Result<Layout> {
    s.fleet_layout().map_err(|e| anyhow::anyhow!("{e}"))
}

/// One message on the fleet's water, for `fleet-links.csv`.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelRow {
    /// The vehicle whose loop it belongs to.
    pub vehicle: usize,
    /// `sensor` (a report, vehicle → station) or `actuator` (a packet).
    pub link: &'static str,
    /// Its sequence number.
    pub seq: u64,
    /// The sending and the receiving modem.
    pub from: usize,
    /// See `from`.
    pub to: usize,
    /// Payload bytes.
    pub bytes: usize,
    /// When it was offered, s.
    pub offered_s: f64,
    /// Its transmission at the sender, s (empty if dropped).
    pub sent_start_s: Option<f64>,
    /// See `sent_start_s`.
    pub sent_end_s: Option<f64>,
    /// Its last bit at the receiver, s.
    pub at_s: f64,
    /// `received`, `collision`, `deaf`, `lost` or `dropped`.
    pub fate: &'static str,
}

/// The link frames of one vehicle as they travel on its link keys
/// ([`Keys::fleet_sensor`](murmur_common::keys::Keys::fleet_sensor): every report offered
/// to its modem; [`Keys::fleet_actuator`](murmur_common::keys::Keys::fleet_actuator): every
/// packet its modem received): what a tap on those keys counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkFrames {
    /// Reports, and their frames' bytes.
    pub sensor_messages: u64,
    /// See `sensor_messages`.
    pub sensor_bytes: u64,
    /// Packets delivered, and their frames' bytes.
    pub actuator_messages: u64,
    /// See `actuator_messages`.
    pub actuator_bytes: u64,
}

/// One vehicle's result.
#[derive(Debug, Clone, Serialize)]
pub struct VehicleResult {
    /// Its index.
    pub vehicle: usize,
    /// Its modem and its controller's.
    pub modems: [usize; 2],
    /// Its link frames (what a tap on its link keys counts).
    pub link_frames: LinkFrames,
    /// Whether it stayed in its funnel to the horizon.
    pub held: bool,
    /// Its run's summary.
    pub summary: Summary,
}

/// The fleet's summary (`summary.json` of a fleet run).
#[derive(Debug, Clone, Serialize)]
pub struct FleetSummary {
    /// The scenario's name.
    pub name: String,
    /// N.
    pub vehicles: usize,
    /// How many stayed in their funnels to the horizon.
    pub held: usize,
    /// The TDMA slot, s (none under polling and ALOHA).
    pub slot_s: Option<f64>,
    /// The TDMA cycle, the polling round, or under ALOHA the longest of the members' own
    /// cycles, s.
    pub cycle_s: f64,
    /// Per vehicle.
    pub members: Vec<VehicleResult>,
    /// The channel.
    pub channel: Report,
}

/// A fleet run: each vehicle's run, the channel's messages and the summary.
#[derive(Debug)]
pub struct FleetRun {
    /// Vehicle k's scenario, with its place in the cycle.
    pub members: Vec<Scenario>,
    /// Vehicle k's run (its trace and summary; its `links` are empty: the channel's
    /// messages are in `channel`).
    pub runs: Vec<Run>,
    /// Every message's fate, in the medium's order.
    pub channel: Vec<ChannelRow>,
    /// The summary.
    pub summary: FleetSummary,
}

/// What one round of a vehicle's plant gives the station.
#[derive(Debug, Clone)]
pub struct Stepped {
    /// The reports it offered to its modem since the last step, in offer order.
    pub reports: Vec<Offer<Uplink>>,
    /// Every report still to come is offered at or after this.
    pub offers_before: SimTime,
    /// It has stopped.
    pub stopped: bool,
    /// It stopped at the horizon.
    pub at_horizon: bool,
    /// Rows recorded so far.
    pub rows_recorded: u64,
    /// The simulated time it covered (the end of its last integrated sample).
    pub simulated: SimTime,
}

/// A vehicle's plant as the station drives it: in this process ([`LocalPlant`]) or in its
/// own ([`crate::fleet_net`]). The station's loop is the same for both, so every process
/// count gives the same bytes.
pub trait PlantSide {
    /// Hands over the commands the medium delivered since the last step and the bound
    /// before which no other arrives: the plant advances as far as that allows, and
    /// [`receive`](Self::receive) gives what it did. The station sends every plant its
    /// step before it receives any (the plants of a round are independent).
    fn send(&mut self, known_before: SimTime, commands: Vec<Delivery<Downlink>>) -> Result<()>;
    /// What the plant did in the step last sent.
    fn receive(&mut self) -> Result<Stepped>;
    /// Stops the plant (its controller failed, the run was interrupted).
    fn abort(&mut self, why: &str) -> Result<()>;
    /// Ends the plant: its rows and its report.
    fn finish(
        self,
    ) -> Result<(
        Vec<murmur_common::trace::PlantRow>,
        murmur_common::report::SideReport,
    )>;
}

/// A vehicle's plant endpoint in this process (a step sent runs when it is received).
#[derive(Debug)]
pub struct LocalPlant(
    pub PlantEndpoint,
    Option<(SimTime, Vec<Delivery<Downlink>>)>,
);

impl LocalPlant {
    /// `p`, with no step sent.
    pub fn new(p: PlantEndpoint) -> Self {
        Self(p, None)
    }
}

impl PlantSide for LocalPlant {
    fn send(&mut self, known_before: SimTime, commands: Vec<Delivery<Downlink>>) -> Result<()> {
        self.1 = Some((known_before, commands));
        Ok(())
    }

    fn receive(&mut self) -> Result<Stepped> {
        let Some((known_before, commands)) = self.1.take() else {
            bail!("no step was sent");
        };
        let p = &mut self.0;
        for d in commands {
            p.deliver_command(d);
        }
        p.set_commands_known_before(known_before);
        let pp = p.advance(&mut Vec::new());
        let mut reports = Vec::new();
        p.take_offers(&mut reports);
        Ok(Stepped {
            reports,
            offers_before: p.offers_before(),
            stopped: pp.finished,
            at_horizon: p.stop() == Some(&PlantStop::Horizon),
            rows_recorded: p.rows_recorded(),
            simulated: p.simulated(),
        })
    }

    fn abort(&mut self, why: &str) -> Result<()> {
        self.0.abort(why);
        Ok(())
    }

    fn finish(
        mut self,
    ) -> Result<(
        Vec<murmur_common::trace::PlantRow>,
        murmur_common::report::SideReport,
    )> {
        let report = self.0.report(None);
        Ok((self.0.rows().to_vec(), report))
    }
}

/// What one step of a vehicle's controller gives the station.
#[derive(Debug, Clone, Copy)]
pub struct Controlled {
    /// Every packet still to come is offered at or after this.
    pub offers_before: SimTime,
    /// It has stopped.
    pub finished: bool,
    /// It stopped because it failed.
    pub failed: bool,
}

/// A vehicle's controller as the station drives it: in the station's process
/// ([`LocalController`]) or in its own ([`crate::fleet_net`]). It holds no channel model:
/// it is handed the reports the medium delivered to its modem and offers its packets.
pub trait ControllerSide {
    /// A report the medium delivered to the controller's modem.
    fn deliver(&mut self, d: Delivery<Uplink>);
    /// Every report still to come arrives at or after `known_before`: the controller
    /// processes every sample before it; [`receive`](Self::receive) gives its packets.
    fn send(&mut self, known_before: SimTime) -> Result<()>;
    /// The packets it offered in the step last sent, into `offers`, and its progress.
    fn receive(&mut self, offers: &mut Vec<Offer<Downlink>>) -> Result<Controlled>;
    /// The plant stopped early after `rows` rows: finish those samples (their packets go
    /// nowhere).
    fn finish_after_plant(&mut self, rows: u64) -> Result<()>;
    /// Stops the controller (the run was interrupted).
    fn abort(&mut self, why: &str) -> Result<()>;
    /// Ends the controller: its rows and its report.
    fn finish(
        self,
    ) -> Result<(
        Vec<murmur_common::trace::ControllerRow>,
        murmur_common::report::SideReport,
    )>;
}

/// A vehicle's controller endpoint in the station's process.
#[derive(Debug)]
pub struct LocalController(pub ControllerEndpoint, Option<SimTime>);

impl LocalController {
    /// `c`, with no step sent.
    pub fn new(c: ControllerEndpoint) -> Self {
        Self(c, None)
    }
}

impl ControllerSide for LocalController {
    fn deliver(&mut self, d: Delivery<Uplink>) {
        self.0.deliver(d);
    }

    fn send(&mut self, known_before: SimTime) -> Result<()> {
        self.1 = Some(known_before);
        Ok(())
    }

    fn receive(&mut self, offers: &mut Vec<Offer<Downlink>>) -> Result<Controlled> {
        let Some(known_before) = self.1.take() else {
            bail!("no step was sent");
        };
        let cp = self.0.advance(known_before, offers);
        Ok(Controlled {
            offers_before: cp.offers_before,
            finished: cp.finished,
            failed: matches!(self.0.stop(), Some(ControllerStop::Failed(_))),
        })
    }

    fn finish_after_plant(&mut self, rows: u64) -> Result<()> {
        self.0.finish_after_plant(rows, &mut Vec::new());
        Ok(())
    }

    fn abort(&mut self, why: &str) -> Result<()> {
        self.0.abort(why);
        Ok(())
    }

    fn finish(
        self,
    ) -> Result<(
        Vec<murmur_common::trace::ControllerRow>,
        murmur_common::report::SideReport,
    )> {
        let report = self.0.report(None);
        Ok((self.0.rows().to_vec(), report))
    }
}

/// One vehicle's loop: its plant, its controller, and what the station holds for them.
struct Loop<P, C> {
    plant: P,
    ctl: C,
    /// Reports and packets on the water, by sequence number.
    reports: BTreeMap<u64, Uplink>,
    packets: BTreeMap<u64, Downlink>,
    /// Commands delivered since the plant's last step.
    delivered: Vec<Delivery<Downlink>>,
    /// The plant's last step said it had stopped.
    plant_stopped: bool,
    /// The simulated time its plant covered, as of its last step.
    simulated: SimTime,
    frames: LinkFrames,
    /// Its messages' fates, as its `links.csv` (and its recording's link channels).
    links: Vec<LinkEvent>,
    done: bool,
}

/// Runs the fleet of `s` to its horizon in this process (module docs). Each vehicle stops
/// on its own (its funnel left, its state diverged); the others go on.
///
/// # Errors
/// The layout's ([`layout`]), or an endpoint that cannot be built.
pub fn run(s: &Scenario) -> Result<FleetRun> {
    let l = layout(s)?;
    let mut plants = Vec::with_capacity(l.members.len());
    for (k, m) in l.members.iter().enumerate() {
        plants.push(LocalPlant::new(
            PlantEndpoint::new_external(m).with_context(|| format!("vehicle {k}"))?,
        ));
    }
    let controllers = local_controllers(&l)?;
    drive(s, l, plants, controllers)
}

/// Every member's controller endpoint, in the station's process.
pub fn local_controllers(l: &Layout) -> Result<Vec<LocalController>> {
    l.members
        .iter()
        .enumerate()
        .map(|(k, m)| {
            Ok(LocalController::new(
                ControllerEndpoint::new(m).with_context(|| format!("vehicle {k}"))?,
            ))
        })
        .collect()
}

/// The station's loop over `plants` and `controllers` (one each per member of `layout`, in
/// order): the fleet's run, wherever they are (module docs).
pub fn drive<P: PlantSide, C: ControllerSide>(
    s: &Scenario,
    layout: Layout,
    plants: Vec<P>,
    controllers: Vec<C>,
) -> Result<FleetRun> {
    let Layout {
        members,
        mut medium,
        modems,
        slot,
        cycle,
    } = layout;
    let n = members.len();
    let mut loops = Vec::with_capacity(n);
    if plants.len() != n || controllers.len() != n {
        bail!(
            "{n} vehicles, {} plants and {} controllers",
            plants.len(),
            controllers.len()
        );
    }
    for (plant, ctl) in plants.into_iter().zip(controllers) {
        loops.push(Loop {
            plant,
            ctl,
            reports: BTreeMap::new(),
            packets: BTreeMap::new(),
            delivered: Vec::new(),
            plant_stopped: false,
            simulated: SimTime::ZERO,
            frames: LinkFrames::default(),
            links: Vec::new(),
            done: false,
        });
    }
    let bytes = |id| members[0].payload_bytes(id);
    let (report_bytes, packet_bytes) = (bytes(LinkId::Sensor), bytes(LinkId::Actuator));
    // Each side's promise: every offer still to come is at or after it.
    let mut plant_promise = vec![SimTime::ZERO; n];
    let mut ctl_promise = vec![SimTime::ZERO; n];
    let mut channel = Vec::new();
    let mut offers = Vec::new();
    let mut failure: Option<String> = None;
    // The controllers' first Done, as in the pair's lockstep.
    for l in loops.iter_mut() {
        l.ctl.send(SimTime::ZERO)?;
    }
    for (k, l) in loops.iter_mut().enumerate() {
        let cp = l
            .ctl
            .receive(&mut offers)
            .with_context(|| format!("vehicle {k}'s controller"))?;
        offer_packets(
            &mut medium,
            modems,
            k,
            l,
            &mut offers,
            packet_bytes,
            &mut failure,
        );
        ctl_promise[k] = cp.offers_before;
    }
    while loops.iter().any(|l| !l.done) && failure.is_none() {
        if let Some(i) = crate::signals::interrupted() {
            for l in &mut loops {
                if !l.done {
                    l.plant.abort(&i.to_string())?;
                }
                l.ctl.abort(&i.to_string())?;
            }
            break;
        }
        for (k, l) in loops.iter_mut().enumerate() {
            if !l.done {
                l.plant
                    .send(
                        medium.known_before(modems.vehicle(k)),
                        std::mem::take(&mut l.delivered),
                    )
                    .with_context(|| format!("vehicle {k}'s plant"))?;
            }
        }
        for (k, l) in loops.iter_mut().enumerate() {
            if l.done {
                continue;
            }
            let st = l
                .plant
                .receive()
                .with_context(|| format!("vehicle {k}'s plant"))?;
            for o in st.reports {
                l.frames.sensor_messages += 1;
                l.frames.sensor_bytes += frame_len(|b| Uplink::encode_frame(&o.as_frame(), b))?;
                let to = Destination::Modem(modems.station(k));
                if let Err(e) = medium.offer(modems.vehicle(k), o.at, o.seq, report_bytes, to) {
                    failure.get_or_insert(format!("vehicle {k}'s report {}: {e}", o.seq));
                }
                l.reports.insert(o.seq, o.msg);
            }
            plant_promise[k] = st.offers_before;
            l.plant_stopped = st.stopped;
            l.simulated = st.simulated;
            if st.stopped && !st.at_horizon {
                // Stopped early: the controller finishes the samples the plant measured.
                l.ctl.finish_after_plant(st.rows_recorded)?;
                l.done = true;
                plant_promise[k] = SimTime::MAX;
                ctl_promise[k] = SimTime::MAX;
            }
        }
        step_medium(
            &mut medium,
            modems,
            &promises(modems, &plant_promise, &ctl_promise),
            &mut loops,
            &mut channel,
            &mut failure,
        );
        for (k, l) in loops.iter_mut().enumerate() {
            if !l.done {
                l.ctl
                    .send(medium.known_before(modems.station(k)))
                    .with_context(|| format!("vehicle {k}'s controller"))?;
            }
        }
        for (k, l) in loops.iter_mut().enumerate() {
            if l.done {
                continue;
            }
            let cp = l
                .ctl
                .receive(&mut offers)
                .with_context(|| format!("vehicle {k}'s controller"))?;
            if cp.failed {
                offers.clear();
                l.plant.abort("the controller failed")?;
                l.done = true;
                plant_promise[k] = SimTime::MAX;
                ctl_promise[k] = SimTime::MAX;
                continue;
            }
            offer_packets(
                &mut medium,
                modems,
                k,
                l,
                &mut offers,
                packet_bytes,
                &mut failure,
            );
            ctl_promise[k] = cp.offers_before;
            if cp.finished && l.plant_stopped {
                l.done = true;
                plant_promise[k] = SimTime::MAX;
                ctl_promise[k] = SimTime::MAX;
            }
        }
        step_medium(
            &mut medium,
            modems,
            &promises(modems, &plant_promise, &ctl_promise),
            &mut loops,
            &mut channel,
            &mut failure,
        );
    }
    if let Some(f) = failure {
        bail!("the fleet's medium refused a message: {f}");
    }
    let mut runs = Vec::with_capacity(n);
    let mut results = Vec::with_capacity(n);
    for (k, (m, l)) in members.iter().zip(loops).enumerate() {
        let Loop {
            plant,
            ctl,
            frames,
            mut links,
            ..
        } = l;
        let (plant_rows, p) = plant
            .finish()
            .with_context(|| format!("vehicle {k}'s plant at the end"))?;
        let (ctl_rows, c) = ctl
            .finish()
            .with_context(|| format!("vehicle {k}'s controller at the end"))?;
        let mut run = crate::assemble::assemble(m, &plant_rows, &ctl_rows, &p, &c);
        links.sort_by(murmur_common::trace::link_order);
        run.links = links;
        let held = run.summary.status == murmur_common::trace::RunStatus::Complete
            && run.summary.funnel_held;
        results.push(VehicleResult {
            vehicle: k,
            modems: [modems.vehicle(k), modems.station(k)],
            link_frames: frames,
            held,
            summary: run.summary.clone(),
        });
        runs.push(run);
    }
    let summary = FleetSummary {
        name: s.name.clone(),
        vehicles: n,
        held: results.iter().filter(|r| r.held).count(),
        slot_s: slot.map(|s| s.as_secs_f64()),
        cycle_s: cycle.as_secs_f64(),
        members: results,
        channel: medium.report(),
    };
    Ok(FleetRun {
        members,
        runs,
        channel,
        summary,
    })
}

/// Writes a fleet run into `dir`: `summary.json` (the [`FleetSummary`]), `fleet-links.csv`
/// (every message's fate on the water), `scenario.toml` (the fleet's scenario as used)
/// and one folder `vehicle-K/` per vehicle with its `trace.csv`, `summary.json`,
/// `scenario.toml` (its own, with its place in the cycle) and `provenance.json`; with
/// `mcap`, `run.mcap` with every vehicle under `/vehicle-K`
/// ([`crate::record::write_fleet_mcap`]), written last (its failure is returned after the
/// rest is on disk).
pub fn write_folder(dir: &std::path::Path, s: &Scenario, run: &FleetRun, mcap: bool) -> Result<()> {
    use crate::output::{write_rows, write_run_with, WriteOptions};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (k, (m, r)) in run.members.iter().zip(&run.runs).enumerate() {
        let sub = dir.join(format!("vehicle-{k}"));
        write_run_with(&sub, m, r, WriteOptions { mcap: false })
            .with_context(|| format!("writing {}", sub.display()))?;
    }
    write_rows(&dir.join("fleet-links.csv"), &run.channel)
        .with_context(|| format!("writing {}", dir.join("fleet-links.csv").display()))?;
    std::fs::write(dir.join("scenario.toml"), s.to_toml())
        .with_context(|| format!("writing {}", dir.join("scenario.toml").display()))?;
    let json = serde_json::to_string_pretty(&run.summary)?;
    std::fs::write(dir.join("summary.json"), json + "\n")
        .with_context(|| format!("writing {}", dir.join("summary.json").display()))?;
    let path = dir.join(crate::record::MCAP_FILE);
    if mcap {
        let members: Vec<(&Scenario, &Run)> = run.members.iter().zip(&run.runs).collect();
        crate::record::write_fleet_mcap(&path, s, &members)
            .with_context(|| format!("writing {} (the other files are written)", path.display()))?;
    } else if path.exists() {
        // A recording left by an earlier run in this folder would not be this run's.
        std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
    }
    Ok(())
}

/// The fleet's result as text: one line per vehicle, then the channel.
pub fn text(f: &FleetSummary) -> String {
    let mut out = format!(
        "fleet {} of {}: {} held their funnels ({})\n{:>7}  {:<18} {:>10} {:>10} {:>10} {:>8}\n",
        f.name,
        f.vehicles,
        f.held,
        share(f),
        "vehicle",
        "status",
        "MSE x",
        "MSE y",
        "MSE z",
        "packets"
    );
    for m in &f.members {
        let mse = |i: usize| m.summary.mse[i].map_or("-".to_string(), |v| format!("{v:.5}"));
        let status = if m.held {
            "held".to_string()
        } else {
            m.summary
                .violation
                .as_ref()
                .map_or(format!("{:?}", m.summary.status), |v| {
                    format!("s{} left at {:.3} s", v.axis, v.t)
                })
        };
        out += &format!(
            "{:>7}  {:<18} {:>10} {:>10} {:>10} {:>8}\n",
            m.vehicle,
            status,
            mse(0),
            mse(1),
            mse(2),
            m.summary.events
        );
    }
    let c = &f.channel;
    out += &format!(
        "channel: {} over {:.1} s, utilisation {:.3}, load {:.3}; fates at the receivers: {} received, {} collisions, {} deaf, {} lost, {} dropped\n",
        c.mac, c.elapsed_s, c.utilisation, c.load, c.fates.received, c.fates.collisions, c.fates.deaf, c.fates.lost, c.fates.dropped
    );
    out
}

/// How the fleet shared the water, in words (the text's and the figure's).
pub(crate) fn share(f: &FleetSummary) -> String {
    match f.slot_s {
        Some(slot) => format!("TDMA slot {slot:.3} s, cycle {:.3} s", f.cycle_s),
        None if f.channel.mac == "aloha" => {
            format!(
                "ALOHA, each loop on its own cycle (the longest {:.3} s)",
                f.cycle_s
            )
        }
        None => format!("{}, round {:.3} s", f.channel.mac, f.cycle_s),
    }
}

/// The length of the frame `encode` writes.
fn frame_len(
    encode: impl FnOnce(&mut Vec<u8>) -> Result<(), murmur_common::wire::WireError>,
) -> Result<u64> {
    let mut buf = Vec::new();
    encode(&mut buf)?;
    Ok(buf.len() as u64)
}

/// Each modem's promise: a vehicle modem's its plant's; a station modem's the earliest of
/// its controllers' (one each under TDMA, all of them on polling's shared modem).
fn promises(modems: FleetModems, plant: &[SimTime], ctl: &[SimTime]) -> Vec<SimTime> {
    let mut p = vec![SimTime::MAX; modems.count()];
    for (k, (&a, &b)) in plant.iter().zip(ctl).enumerate() {
        p[modems.vehicle(k)] = a;
        let st = &mut p[modems.station(k)];
        *st = (*st).min(b);
    }
    p
}

/// Controller k's offers to its station modem.
fn offer_packets<P, C>(
    medium: &mut FleetMedium,
    modems: FleetModems,
    k: usize,
    l: &mut Loop<P, C>,
    offers: &mut Vec<Offer<Downlink>>,
    packet_bytes: usize,
    failure: &mut Option<String>,
) {
    for o in offers.drain(..) {
        let r = medium.offer(
            modems.station(k),
            o.at,
            modems.packet_id(k, o.seq),
            packet_bytes,
            Destination::Modem(modems.vehicle(k)),
        );
        if let Err(e) = r {
            failure.get_or_insert(format!("controller {k}'s packet {}: {e}", o.seq));
        }
        l.packets.insert(o.seq, o.msg);
    }
}

/// Advances the medium to the earliest promise and routes what became final: a received
/// report to its controller, a received packet to its vehicle.
fn step_medium<P, C: ControllerSide>(
    medium: &mut FleetMedium,
    modems: FleetModems,
    promise: &[SimTime],
    loops: &mut [Loop<P, C>],
    channel: &mut Vec<ChannelRow>,
    failure: &mut Option<String>,
) {
    let Some(&until) = promise.iter().min() else {
        return;
    };
    // Once every modem is done, the medium is closed at the latest time it reached.
    let until = if until == SimTime::MAX {
        medium.now().max(
            loops
                .iter()
                .map(|l| l.simulated)
                .max()
                .unwrap_or(SimTime::ZERO),
        )
    } else {
        until
    };
    let known: Vec<SimTime> = promise.iter().map(|p| (*p).max(until)).collect();
    let out = match medium.advance(until, &known) {
        Ok(out) => out,
        Err(e) => {
            failure.get_or_insert(format!("advancing to {until}: {e}"));
            return;
        }
    };
    for d in out {
        // A report comes from its vehicle's modem, a packet goes to it.
        let (k, report, seq) = match (modems.vehicle_at(d.from), modems.vehicle_at(d.to)) {
            (Some(k), _) => (k, true, d.message_id),
            (None, Some(k)) => (k, false, modems.packet_seq(d.message_id)),
            (None, None) => continue,
        };
        let r = row(&d, k, report, seq);
        let Some(l) = loops.get_mut(k) else { continue };
        l.links.push(link_event(medium, &r));
        channel.push(r);
        let received = d.fate == DeliveryFate::Received;
        if report {
            if let Some(msg) = l.reports.remove(&d.message_id) {
                if received && !l.done {
                    l.ctl.deliver(Delivery {
                        arrive: d.at,
                        seq: d.message_id,
                        msg,
                    });
                }
            }
        } else if let Some(msg) = l.packets.remove(&seq) {
            if received && !l.done {
                let d = Delivery {
                    arrive: d.at,
                    seq,
                    msg,
                };
                match frame_len(|b| Downlink::encode_frame(&d, b)) {
                    Ok(n) => {
                        l.frames.actuator_messages += 1;
                        l.frames.actuator_bytes += n;
                    }
                    Err(e) => {
                        failure.get_or_insert(format!("vehicle {k}'s packet as a frame: {e}"));
                    }
                }
                l.delivered.push(d);
            }
        }
    }
}

/// A message's row in its vehicle's `links.csv`: the pair's columns, with the fates of the
/// fleet's water (a collision is `lost` with cause `collision`, a frame lost to its SINR
/// `snr`, a receiver that was transmitting `deaf`, a full queue `dropped` with `overflow`),
/// its bits on the air (the frame that carried it) and the range between its modems.
fn link_event(medium: &FleetMedium, r: &ChannelRow) -> LinkEvent {
    let (fate, cause) = match r.fate {
        "received" => ("delivered", None),
        "collision" => ("lost", Some("collision")),
        "deaf" => ("lost", Some("deaf")),
        "lost" => ("lost", Some("snr")),
        _ => ("dropped", Some("overflow")),
    };
    let arrive_s = (fate == "delivered").then_some(r.at_s);
    let air_bits = match (r.sent_start_s, r.sent_end_s) {
        (Some(a), Some(b)) => ((b - a) * medium.frame().bitrate_bps()).round() as u64,
        _ => 0,
    };
    let range_m = medium.water().delay(r.from, r.to).as_secs_f64()
        * murmur_common::channel::DEFAULT_SOUND_SPEED_M_S;
    LinkEvent {
        link: r.link.to_string(),
        id: r.seq,
        offered_s: r.offered_s,
        tx_start_s: r.sent_start_s,
        tx_end_s: r.sent_end_s,
        fate: fate.to_string(),
        cause: cause.map(str::to_string),
        arrive_s,
        latency_s: arrive_s.map(|a| a - r.offered_s),
        payload_bytes: r.bytes as u64,
        air_bits,
        range_m: Some(range_m),
        rl_db: None,
        noise_db: None,
        sinr_db: None,
        per: None,
    }
}

fn row(d: &MediumDelivery, vehicle: usize, report: bool, seq: u64) -> ChannelRow {
    ChannelRow {
        vehicle,
        link: if report { "sensor" } else { "actuator" },
        seq,
        from: d.from,
        to: d.to,
        bytes: d.bytes,
        offered_s: d.offered_at.as_secs_f64(),
        sent_start_s: d.sent.map(|s| s.0.as_secs_f64()),
        sent_end_s: d.sent.map(|s| s.1.as_secs_f64()),
        at_s: d.at.as_secs_f64(),
        fate: match d.fate {
            DeliveryFate::Received => "received",
            DeliveryFate::Collision => "collision",
            DeliveryFate::Deaf => "deaf",
            DeliveryFate::Lost => "lost",
            DeliveryFate::Dropped => "dropped",
        },
    }
}
