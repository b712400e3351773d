//! Station polling against the water's own fates (nothing lost in a round, a lost reply
//! costs the timeout), against TDMA on the same geometry, and what a broadcast packet saves.

use super::polling::{broadcast_saving, Framing, PollSlot, PollTiming, StationPolling, STATION};
use super::schedule::{fates_everywhere, fleet_positions, FleetTdma};
use super::tests_fleet::waters;
use super::water::{Reception, Water};
use super::{preset, WHOI_POWER};
use crate::packet::CommandPacket;
use crate::time::SimTime;

const AIR: SimTime = SimTime::from_millis(410);
const GUARD: SimTime = SimTime::from_millis(100);
const TS: SimTime = SimTime::from_millis(5);

/// 0.41 s frames both ways, a 0.1 s turnaround at the vehicle and a 0.1 s guard at the
/// station (a guard after every frame, as a TDMA slot has), 5 ms samples.
const TIMING: PollTiming = PollTiming {
    poll_airtime: AIR,
    reply_airtime: AIR,
    turnaround: GUARD,
    guard: GUARD,
    sample: TS,
};

fn all_vehicles(w: &Water) -> Vec<usize> {
    (1..w.modems()).collect()
}

/// Puts the polls and the replies of `slots` on the water (a reply only where `replied`).
fn fly(w: &mut Water, slots: &[PollSlot], replied: impl Fn(usize) -> bool) -> Vec<(usize, usize)> {
    let mut sent = Vec::new();
    for s in slots {
        let poll = w.transmit(STATION, s.poll_start, AIR).unwrap();
        sent.push((poll, s.vehicle));
        if replied(s.vehicle) {
            let reply = w.transmit(s.vehicle, s.reply_start, AIR).unwrap();
            sent.push((reply, STATION));
        }
    }
    sent
}

#[test]
fn a_polling_round_loses_nothing_anywhere_under_either_rule() {
    for n in [1, 4, 8] {
        for mut w in waters(&fleet_positions(n)) {
            let p = StationPolling::new(&w, &all_vehicles(&w), &TIMING, None).unwrap();
            let mut t = SimTime::ZERO;
            let mut addressed = Vec::new();
            for _ in 0..5 {
                let (slots, next) = p.round_from(t, |_| true);
                assert_eq!(next, t + p.round(), "{n} vehicles: rounds repeat");
                addressed.extend(fly(&mut w, &slots, |_| true));
                t = next;
            }
            // Each poll at its vehicle and each reply at the station...
            for &(k, at) in &addressed {
                assert_eq!(w.fate(k, at), Reception::Received, "{n} vehicles, tx {k}");
            }
            // ...and every frame at every other modem.
            let (received, lost) = fates_everywhere(&w);
            assert_eq!(lost, 0, "{n} vehicles, {:?}", w.rule());
            assert_eq!(received, 5 * 2 * n * n, "{n} vehicles");
        }
    }
}

#[test]
fn polling_pays_each_vehicles_own_delay_where_tdma_pays_the_longest() {
    // fleet-4: four vehicles 50 m apart, about 1 km from the station.
    let w = Water::new(&fleet_positions(4), 1500.0).unwrap();
    let p = StationPolling::new(&w, &all_vehicles(&w), &TIMING, None).unwrap();
    let tdma = FleetTdma::derived(&w, AIR, GUARD, TS);
    for s in p.slots() {
        // poll + delay + turnaround, reply + delay + guard, each start on the 5 ms grid.
        let d = w.delay(STATION, s.vehicle);
        let reply_start = (AIR + d + GUARD).ceil_to(TS);
        assert_eq!(s.reply_start - s.poll_start, reply_start);
        assert_eq!(s.exchange(), (reply_start + AIR + d + GUARD).ceil_to(TS));
        eprintln!(
            "fleet-4 vehicle {}: delay {d}, exchange {}",
            s.vehicle,
            s.exchange()
        );
    }
    let sum: u64 = p.slots().iter().map(|s| s.exchange().as_nanos()).sum();
    assert_eq!(p.round().as_nanos(), sum);
    // Each vehicle is 1000.2 to 1011.4 m away (0.667 to 0.674 s): exchanges of 2.36 and
    // 2.37 s, a 9.46 s round; TDMA's 1.185 s slots make a 5.925 s cycle for the station
    // and four vehicles, 9.480 s if the station has a slot per vehicle.
    let ms = SimTime::from_millis;
    let exchanges: Vec<SimTime> = p.slots().iter().map(PollSlot::exchange).collect();
    assert_eq!(exchanges, [ms(2360), ms(2360), ms(2370), ms(2370)]);
    assert_eq!(p.round(), ms(9460));
    assert_eq!(p.timeout(), ms(2370));
    assert_eq!(tdma.cycle(), ms(5925));
    let tdma_per_vehicle = SimTime::from_nanos(tdma.slot().as_nanos() * 8);
    assert_eq!(tdma_per_vehicle, ms(9480));
    eprintln!(
        "fleet-4: polling round {}, TDMA cycle {} (one station slot), {} (a station slot per vehicle)",
        p.round(),
        tdma.cycle(),
        tdma_per_vehicle
    );

    // A spread fleet: 250 m north, 500 m east, 1 km south and 2 km west of the station.
    // TDMA pays the longest delay between two vehicles (2 km west to 500 m east, 2.5 km:
    // 1.667 s) in every slot; polling pays each vehicle's own.
    let spread = [
        [0.0, 0.0, 0.0],
        [250.0, 0.0, 0.0],
        [0.0, 500.0, 0.0],
        [-1000.0, 0.0, 0.0],
        [0.0, -2000.0, 0.0],
    ];
    let w = Water::new(&spread, 1500.0).unwrap();
    let p = StationPolling::new(&w, &all_vehicles(&w), &TIMING, None).unwrap();
    let tdma = FleetTdma::derived(&w, AIR, GUARD, TS);
    let exchanges: Vec<SimTime> = p.slots().iter().map(PollSlot::exchange).collect();
    assert_eq!(exchanges, [ms(1360), ms(1690), ms(2360), ms(3690)]);
    assert_eq!(p.round(), ms(9100));
    assert_eq!(tdma.slot(), ms(2180));
    assert_eq!(tdma.cycle(), ms(10_900));
    let shown: Vec<String> = exchanges.iter().map(|e| e.to_string()).collect();
    eprintln!(
        "spread fleet (0.25, 0.5, 1, 2 km): exchanges {}, polling round {}, \
         TDMA slot {}, cycle {} (one station slot), {} (a station slot per vehicle)",
        shown.join(", "),
        p.round(),
        tdma.slot(),
        tdma.cycle(),
        SimTime::from_nanos(tdma.slot().as_nanos() * 8)
    );
}

#[test]
fn a_lost_reply_costs_the_timeout_and_collides_with_nothing() {
    for mut w in waters(&fleet_positions(4)) {
        let p = StationPolling::new(&w, &all_vehicles(&w), &TIMING, None).unwrap();
        // Vehicle 2's reply is sent but the station does not hear it (say it was lost to
        // noise): the station waits the timeout, the farthest exchange, from the poll.
        let (slots, next) = p.round_from(SimTime::ZERO, |v| v != 2);
        let lost = slots[1];
        assert_eq!(lost.vehicle, 2);
        assert_eq!(slots[2].poll_start, lost.poll_start + p.timeout());
        assert_eq!(next, p.round() + p.timeout() - lost.exchange());
        fly(&mut w, &slots, |_| true);
        // The station polls after the reply that it did not hear has passed: nothing on
        // the water is lost, the unheard reply included.
        assert_eq!(fates_everywhere(&w).1, 0, "{:?}", w.rule());
        // A vehicle that did not hear its poll does not reply: nothing is lost either.
        let mut w2 = Water::new(&fleet_positions(4), 1500.0).unwrap();
        fly(&mut w2, &slots, |v| v != 2);
        assert_eq!(fates_everywhere(&w2).1, 0);
    }
    // A given timeout as short as the longest round trip is enough, and rounded up to a
    // sample; a nanosecond less is refused.
    let w = Water::new(&fleet_positions(4), 1500.0).unwrap();
    let p = StationPolling::new(&w, &all_vehicles(&w), &TIMING, None).unwrap();
    let rtt = p.slots().iter().map(PollSlot::round_trip).max().unwrap();
    let ok = StationPolling::new(&w, &[1, 2, 3, 4], &TIMING, Some(rtt.as_secs_f64())).unwrap();
    assert_eq!(ok.timeout(), rtt.ceil_to(TS));
    let short = rtt.as_secs_f64() - 1e-9;
    let e = StationPolling::new(&w, &[1, 2, 3, 4], &TIMING, Some(short))
        .unwrap_err()
        .to_string();
    assert!(e.contains("timeout_s") && e.contains("round trip"), "{e}");
}

#[test]
fn bad_polling_input_is_refused_naming_the_field() {
    let w = Water::new(&fleet_positions(4), 1500.0).unwrap();
    let err = |v: &[usize], t: &PollTiming, timeout: Option<f64>| {
        StationPolling::new(&w, v, t, timeout)
            .unwrap_err()
            .to_string()
    };
    let e = err(&[], &TIMING, None);
    assert!(
        e.starts_with("vehicles:") && e.contains("at least one"),
        "{e}"
    );
    assert!(err(&[0], &TIMING, None).starts_with("vehicles[0]:"));
    assert!(err(&[1, 5], &TIMING, None).starts_with("vehicles[1]:"));
    let e = err(&[1, 2, 1], &TIMING, None);
    assert!(
        e.starts_with("vehicles[2]:") && e.contains("vehicles[0]"),
        "{e}"
    );
    for (field, t) in [
        (
            "poll_airtime",
            PollTiming {
                poll_airtime: SimTime::ZERO,
                ..TIMING
            },
        ),
        (
            "reply_airtime",
            PollTiming {
                reply_airtime: SimTime::ZERO,
                ..TIMING
            },
        ),
        (
            "sample",
            PollTiming {
                sample: SimTime::ZERO,
                ..TIMING
            },
        ),
    ] {
        let e = err(&[1], &t, None);
        assert!(e.starts_with(&format!("{field}: must be > 0")), "{e}");
    }
    for bad in [0.5, -1.0, f64::NAN, f64::INFINITY] {
        let e = err(&[1], &TIMING, Some(bad));
        assert!(e.starts_with("timeout_s:") && e.contains("≥ 2.2568"), "{e}");
    }
}

/// The link framing of `whoi-psk5000`: 256-byte frames, 2048 bytes a packet, 5000 bit/s.
fn whoi_psk() -> Framing {
    let cfg = preset("whoi-psk5000").unwrap();
    let f = Framing {
        frame_bytes: cfg.min_frame_bytes,
        max_packet_bytes: cfg.max_payload_bytes.unwrap(),
        bitrate_bps: cfg.bitrate_bps.unwrap(),
    };
    assert_eq!(
        (f.frame_bytes, f.max_packet_bytes, f.bitrate_bps),
        (256, 2048, 5000.0)
    );
    f
}

#[test]
fn a_broadcast_saves_frames_only_for_short_command_packets_but_station_slots_always() {
    // A packet of H commands is 25 + 12 H bytes (packet.rs); each broadcast section adds a
    // one-byte vehicle address. One 256-byte frame is 0.4096 s, 20.48 J at the WHOI's 50 W.
    let framing = whoi_psk();
    let frame = SimTime::from_nanos(409_600_000);
    let frames = |n: usize| SimTime::from_nanos(frame.as_nanos() * n as u64);
    // fleet-4's longest delay and the 0.1 s guard: what a TDMA slot adds to each packet.
    let w = Water::new(&fleet_positions(4), 1500.0).unwrap();
    let longest = (0..5)
        .flat_map(|i| (0..5).map(move |j| (i, j)))
        .map(|(i, j)| w.delay(i, j))
        .max()
        .unwrap();
    // (commands, vehicles) → (unicast frames, broadcast frames, broadcast packets)
    let cases = [
        ((1, 4), (4, 1, 1)),
        ((1, 8), (8, 2, 1)),
        // The most commands for which one frame serves fleet-4: 4 × (1 + 25 + 36) = 248 B.
        ((3, 4), (4, 1, 1)),
        ((4, 4), (4, 2, 1)),
        ((4, 8), (8, 3, 1)),
        ((19, 4), (4, 4, 1)),
        ((19, 8), (8, 8, 1)),
        ((19, 9), (9, 9, 2)),
    ];
    for ((h, n), (uni, bro, packets)) in cases {
        let bytes = CommandPacket::bytes_for(h);
        let s = broadcast_saving(&framing, n, bytes, 1).unwrap();
        assert_eq!(
            (s.unicast.frames, s.broadcast.frames, s.broadcast.packets),
            (uni, bro, packets),
            "H = {h}, {n} vehicles"
        );
        assert_eq!(s.unicast.packets, n);
        assert_eq!(s.unicast.airtime, frames(uni));
        assert_eq!(s.broadcast.airtime, frames(bro));
        assert_eq!(s.frames_saved(), uni - bro);
        let j = s.energy_saved_j(WHOI_POWER.tx_w);
        assert!((j - 20.48 * (uni - bro) as f64).abs() < 1e-9, "{j}");
        let (us, bs) = (
            s.unicast.slot_time(longest, GUARD),
            s.broadcast.slot_time(longest, GUARD),
        );
        // Each packet not sent saves a slot's delay and guard.
        let per_slot = (longest + GUARD).as_nanos();
        assert_eq!(
            us.as_nanos() - bs.as_nanos(),
            s.airtime_saved().as_nanos() + per_slot * (n - packets) as u64
        );
        eprintln!(
            "H = {h:2} ({bytes:3} B), {n} vehicles: unicast {uni} frames {}, broadcast {bro} \
             frames in {packets} packet(s) {}: saves {} frames, {}, {j:.2} J at 50 W; station \
             slot time on fleet-4 (longest delay {longest}, guard 0.1 s) {us} against {bs}",
            s.unicast.airtime,
            s.broadcast.airtime,
            s.frames_saved(),
            s.airtime_saved()
        );
    }
}

#[test]
fn bad_broadcast_input_is_refused_naming_the_field() {
    let f = whoi_psk();
    let e = |f: &Framing, n, b| broadcast_saving(f, n, b, 1).unwrap_err().to_string();
    assert!(e(&f, 0, 253).starts_with("vehicles:"));
    assert!(e(&f, 4, 0).starts_with("command_bytes:"));
    assert!(
        e(&f, 4, 2048).starts_with("command_bytes:"),
        "a section over a packet"
    );
    let zero = Framing {
        frame_bytes: 0,
        ..f
    };
    assert!(e(&zero, 4, 253).starts_with("frame_bytes:"));
    let small = Framing {
        max_packet_bytes: 100,
        ..f
    };
    assert!(e(&small, 4, 50).starts_with("max_packet_bytes:"));
    let slow = Framing {
        bitrate_bps: 0.0,
        ..f
    };
    assert!(e(&slow, 4, 253).starts_with("bitrate_bps:"));
}
