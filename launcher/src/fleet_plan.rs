//! `murmur scenario fleet FILE`: what a fleet would ask of its one water, before it runs
//! (issue 19).
//!
//! From the scenario's `[fleet]` ([`Scenario::fleet_members`]) and its `[station]`, the
//! station is modem 0 and vehicle k modem k + 1, each at its start. With the frames of the
//! scenario's actuator modem (its report and its packet, [`Scenario::payload_bytes`]) and its
//! TDMA guard, the plan gives:
//!
//! - **TDMA over every modem** ([`FleetTdma::derived`]): the slot (the longer frame, the
//!   longest delay between two modems and the guard, up to a sample), the cycle, and so how
//!   often each vehicle may report and how often the station may send, against the cycle of
//!   the scenario's own pair (the station and vehicle 0 alone);
//! - **station polling** ([`StationPolling`]): the round, each vehicle's exchange;
//! - **pure ALOHA** with a station modem per controller, each loop on its own pair's cycle C
//!   at an independent uniform phase (what `fleet.mac = "aloha"` runs): the offered load
//!   G = N (T_r + T_p) / C, and the chance that a report (airtime T_r) meets none of the
//!   other loops' frames at its receiver, (1 − (3 T_r + T_p) / C)^(N − 1): another loop's
//!   report overlaps it in a window T_r + T_r of its phase, its packet in T_r + T_p, and the
//!   two windows are disjoint (its slots are), whatever the delays (a uniform phase shifted
//!   by a delay is still uniform); with every slot sending;
//! - **a broadcast** of the station's packets ([`broadcast_saving`]): frames and airtime
//!   saved against one packet per vehicle;
//! - **what `murmur run` runs** ([`crate::fleet_run::layout`]): its MAC over its modems
//!   (TDMA over 2N, a station modem per controller, or N + 1 with one shared; polling;
//!   ALOHA), its slot and cycle.

use anyhow::{bail, Context, Result};
use murmur_common::channel::fleet::FrameTiming;
use murmur_common::channel::polling::{broadcast_saving, Framing, PollTiming, StationPolling};
use murmur_common::channel::schedule::FleetTdma;
use murmur_common::channel::water::Water;
use murmur_common::channel::{MacConfig, MediumConfig, DEFAULT_SOUND_SPEED_M_S};
use murmur_common::config::{LinkId, Scenario};
use murmur_common::time::SimTime;
use serde::Serialize;

/// One vehicle of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct Member {
    /// Its index in the fleet.
    pub vehicle: usize,
    /// Its modem in the water (the station is 0).
    pub modem: usize,
    /// Its scenario's name.
    pub name: String,
    /// Its seed.
    pub seed: u64,
    /// Where it starts, NED, m.
    pub start_m: [f64; 3],
    /// Its range to the station at the start, m.
    pub station_range_m: f64,
}

/// What the fleet asks of its water (module docs). Times in s.
#[derive(Debug, Clone, Serialize)]
pub struct FleetPlan {
    /// The vehicles.
    pub members: Vec<Member>,
    /// A report's and a packet's modelled payload, bytes.
    pub report_bytes: usize,
    /// See `report_bytes`.
    pub packet_bytes: usize,
    /// Their airtimes on the actuator modem.
    pub report_airtime_s: f64,
    /// See `report_airtime_s`.
    pub packet_airtime_s: f64,
    /// The longest delay between two modems.
    pub longest_delay_s: f64,
    /// TDMA over every modem: the slot and the cycle (one report per vehicle, one station
    /// slot per cycle).
    pub tdma_slot_s: f64,
    /// See `tdma_slot_s`.
    pub tdma_cycle_s: f64,
    /// The cycle of the station and vehicle 0 alone (the scenario's own pair).
    pub pair_cycle_s: f64,
    /// Station polling: the round, and each vehicle's exchange.
    pub polling_round_s: f64,
    /// See `polling_round_s`.
    pub polling_exchanges_s: Vec<f64>,
    /// Pure ALOHA (module docs): each loop's cycle C, s (the scenario's own pair's).
    pub aloha_cycle_s: Option<f64>,
    /// See `aloha_cycle_s`: the offered load G.
    pub aloha_load: Option<f64>,
    /// See `aloha_cycle_s`: the chance that a report meets no other loop's frame.
    pub aloha_report_clear: Option<f64>,
    /// One packet per vehicle, and one broadcast for all: frames and airtime.
    pub unicast_frames: usize,
    /// See `unicast_frames`.
    pub broadcast_frames: usize,
    /// See `unicast_frames`.
    pub unicast_airtime_s: f64,
    /// See `unicast_frames`.
    pub broadcast_airtime_s: f64,
    /// What `murmur run` runs ([`crate::fleet_run::layout`]): `fleet.mac`, `tdma` (over
    /// 2N modems, a station modem per controller) or `polling` (over N + 1, one station
    /// modem).
    pub run_mac: &'static str,
    /// Its TDMA slot (`None` under polling, or where it would not run, with the reason in
    /// `run_refused`).
    pub run_slot_s: Option<f64>,
    /// Its TDMA cycle or polling round.
    pub run_cycle_s: Option<f64>,
    /// Whether its controllers share one station modem.
    pub run_shared: bool,
    /// Why `murmur run` would refuse the fleet, if it would.
    pub run_refused: Option<String>,
}

/// A broadcast section's address, bytes (the vehicle it is for).
const ADDRESS_BYTES: usize = 1;

/// The plan of `s` (module docs).
///
/// # Errors
/// Without `[station]`, or if the actuator link's modem has no bit rate or models its own
/// losses (the fleet's water decides those), or the geometry is refused (naming the field).
pub fn plan(s: &Scenario) -> Result<FleetPlan> {
    let Some(station) = &s.station else {
        bail!("a fleet plan needs [station] (where the station's modem is): the scenario has none");
    };
    let members = s.fleet_members().context("expanding [fleet]")?;
    let mut positions = vec![station.position_m];
    positions.extend(members.iter().map(|m| m.initial.eta_m));
    let water = Water::new(&positions, DEFAULT_SOUND_SPEED_M_S)
        .map_err(|e| anyhow::anyhow!("the fleet's water: {e}"))?;
    let link = s
        .links
        .actuator
        .resolve("links.actuator")
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let frame = FrameTiming::from_link(&link)
        .map_err(|e| anyhow::anyhow!("links.actuator as a fleet's modem: {e}"))?;
    let (report_bytes, packet_bytes) = (
        s.payload_bytes(LinkId::Sensor),
        s.payload_bytes(LinkId::Actuator),
    );
    let (report_air, packet_air) = (frame.airtime(report_bytes), frame.airtime(packet_bytes));
    let guard = match &s.medium {
        MediumConfig::HalfDuplexPair {
            mac: MacConfig::Tdma { guard_s, .. },
        } => *guard_s,
        _ => murmur_common::channel::medium::DEFAULT_TDMA_GUARD_S,
    };
    let guard = SimTime::from_secs_f64(guard).unwrap_or(SimTime::ZERO);
    let sample = s.time.sample();
    let airtime = report_air.max(packet_air);
    let tdma = FleetTdma::derived(&water, airtime, guard, sample);
    let pair = Water::new(&positions[..2], DEFAULT_SOUND_SPEED_M_S)
        .map_err(|e| anyhow::anyhow!("the scenario's pair: {e}"))?;
    let pair_cycle = FleetTdma::derived(&pair, airtime, guard, sample).cycle();
    let vehicles: Vec<usize> = (1..positions.len()).collect();
    let timing = PollTiming {
        poll_airtime: packet_air,
        reply_airtime: report_air,
        turnaround: guard,
        guard,
        sample,
    };
    let polling = StationPolling::new(&water, &vehicles, &timing, None)
        .map_err(|e| anyhow::anyhow!("station polling: {e}"))?;
    // The modem's own framing: its padded frame and its largest packet (a link without a
    // limit sends any packet whole).
    let framing = Framing {
        frame_bytes: link.min_frame_bytes.max(1),
        max_packet_bytes: link.max_payload_bytes.unwrap_or(usize::MAX),
        bitrate_bps: frame.bitrate_bps(),
    };
    let saving = broadcast_saving(&framing, members.len(), packet_bytes, ADDRESS_BYTES)
        .map_err(|e| anyhow::anyhow!("broadcast: {e}"))?;
    let run = crate::fleet_run::layout(s);
    let n = members.len() as f64;
    let aloha_cycle = s.tdma().map(|t| t.cycle().as_secs_f64());
    let (tr, tp) = (report_air.as_secs_f64(), packet_air.as_secs_f64());
    let members = members
        .iter()
        .enumerate()
        .map(|(k, m)| Member {
            vehicle: k,
            modem: k + 1,
            name: m.name.clone(),
            seed: m.seed,
            start_m: m.initial.eta_m,
            station_range_m: (nalgebra::Vector3::from(m.initial.eta_m)
                - nalgebra::Vector3::from(station.position_m))
            .norm(),
        })
        .collect();
    Ok(FleetPlan {
        members,
        report_bytes,
        packet_bytes,
        report_airtime_s: report_air.as_secs_f64(),
        packet_airtime_s: packet_air.as_secs_f64(),
        longest_delay_s: water.longest_delay().as_secs_f64(),
        tdma_slot_s: tdma.slot().as_secs_f64(),
        tdma_cycle_s: tdma.cycle().as_secs_f64(),
        pair_cycle_s: pair_cycle.as_secs_f64(),
        polling_round_s: polling.round().as_secs_f64(),
        polling_exchanges_s: polling
            .slots()
            .iter()
            .map(|p| p.exchange().as_secs_f64())
            .collect(),
        aloha_cycle_s: aloha_cycle,
        aloha_load: aloha_cycle.map(|c| n * (tr + tp) / c),
        aloha_report_clear: aloha_cycle.map(|c| (1.0 - (3.0 * tr + tp) / c).max(0.0).powf(n - 1.0)),
        unicast_frames: saving.unicast.frames,
        broadcast_frames: saving.broadcast.frames,
        unicast_airtime_s: saving.unicast.airtime.as_secs_f64(),
        broadcast_airtime_s: saving.broadcast.airtime.as_secs_f64(),
        run_mac: s.fleet.as_ref().map(|f| f.mac).unwrap_or_default().as_str(),
        run_slot_s: run
            .as_ref()
            .ok()
            .and_then(|l| l.slot)
            .map(|t| t.as_secs_f64()),
        run_cycle_s: run.as_ref().ok().map(|l| l.cycle.as_secs_f64()),
        run_shared: run.as_ref().is_ok_and(|l| l.modems.shared()),
        run_refused: run.as_ref().err().map(|e| format!("{e:#}")),
    })
}

/// The plan as text.
pub fn text(p: &FleetPlan) -> String {
    let mut out = format!(
        "fleet of {} (the station is modem 0)\n{:>7} {:>5}  {:<24} {:>20}  {:<28} {:>9}\n",
        p.members.len(),
        "vehicle",
        "modem",
        "name",
        "seed",
        "start NED (m)",
        "range (m)"
    );
    for m in &p.members {
        let start = format!(
            "[{:.1}, {:.1}, {:.1}]",
            m.start_m[0], m.start_m[1], m.start_m[2]
        );
        out += &format!(
            "{:>7} {:>5}  {:<24} {:>20}  {:<28} {:>9.1}\n",
            m.vehicle, m.modem, m.name, m.seed, start, m.station_range_m
        );
    }
    let n = p.members.len();
    out += &format!(
        "frames: report {} B ({:.4} s), packet {} B ({:.4} s); longest delay between two modems {:.3} s\n",
        p.report_bytes, p.report_airtime_s, p.packet_bytes, p.packet_airtime_s, p.longest_delay_s
    );
    out += &format!(
        "TDMA over {} modems: slot {:.3} s, cycle {:.3} s: each vehicle reports every {:.3} s and the station \
         sends once per cycle for all {n} (the pair alone: a {:.3} s cycle, {:.2}x faster)\n",
        n + 1,
        p.tdma_slot_s,
        p.tdma_cycle_s,
        p.tdma_cycle_s,
        p.pair_cycle_s,
        p.tdma_cycle_s / p.pair_cycle_s
    );
    let ex: Vec<String> = p
        .polling_exchanges_s
        .iter()
        .map(|x| format!("{x:.3}"))
        .collect();
    out += &format!(
        "station polling: round {:.3} s (exchanges {} s): each vehicle reports and is sent to once per round\n",
        p.polling_round_s,
        ex.join(", ")
    );
    if let (Some(c), Some(g), Some(clear)) = (p.aloha_cycle_s, p.aloha_load, p.aloha_report_clear) {
        out += &format!(
            "pure ALOHA over {} modems, each loop on its own {c:.3} s cycle at a random phase: offered load \
             G = {g:.3}; a report meets no other loop's frame with probability {clear:.3} (every slot sending)\n",
            2 * n
        );
    }
    out += &format!(
        "the station's packets for all {n}: {} frames ({:.3} s) one per vehicle, {} frames ({:.3} s) as one broadcast\n",
        p.unicast_frames, p.unicast_airtime_s, p.broadcast_frames, p.broadcast_airtime_s
    );
    out += &match (p.run_slot_s, p.run_cycle_s, &p.run_refused) {
        (Some(slot), Some(cycle), _) if p.run_shared => format!(
            "what `murmur run` runs (fleet.mac = \"tdma\", fleet.station_modems = \"one\"): TDMA over {} \
             modems, the station's one modem in a slot after each vehicle's: slot {slot:.3} s, cycle {cycle:.3} s: \
             each vehicle reports and is sent to once per cycle\n",
            n + 1
        ),
        (Some(slot), Some(cycle), _) => format!(
            "what `murmur run` runs (fleet.mac = \"tdma\"): TDMA over {} modems, a station modem per \
             controller: slot {slot:.3} s, cycle {cycle:.3} s: each vehicle reports and is sent to once per cycle\n",
            2 * n
        ),
        (None, Some(cycle), _) if p.run_mac == "aloha" => format!(
            "what `murmur run` runs (fleet.mac = \"aloha\"): pure ALOHA over {} modems, a station modem \
             per controller, each loop on its own cycle (the longest {cycle:.3} s) at a phase drawn from the seed\n",
            2 * n
        ),
        (None, Some(round), _) => format!(
            "what `murmur run` runs (fleet.mac = \"{}\"): one station modem shared by the {n} controllers \
             over {} modems, round {round:.3} s (no turnaround, the guard its members' bounds need): each \
             vehicle's reply carries its report and the poll after it that vehicle's commands, once per round\n",
            p.run_mac,
            n + 1
        ),
        (_, _, Some(why)) => format!("`murmur run` would refuse this fleet: {why}\n"),
        _ => String::new(),
    };
    out
}
