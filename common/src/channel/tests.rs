#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;
use crate::time::SimTime;
use std::collections::HashMap;

fn ms(x: u64) -> SimTime {
    SimTime::from_millis(x)
}

fn secs(x: f64) -> SimTime {
    SimTime::from_secs_f64(x).unwrap()
}

/// A link with a bit rate and framing, no delay, no loss, unbounded FIFO.
fn rated(bps: f64, overhead: usize, min_frame: usize, max_payload: Option<usize>) -> LinkConfig {
    LinkConfig {
        bitrate_bps: Some(bps),
        frame_overhead_bytes: overhead,
        min_frame_bytes: min_frame,
        max_payload_bytes: max_payload,
        ..LinkConfig::default()
    }
}

/// Offers `(t, id, bytes)` in order, calls `finish(t_end)` and returns every outcome.
fn run(link: &mut AcousticLink, offers: &[(SimTime, u64, usize)], t_end: SimTime) -> Vec<Outcome> {
    let mut out = Vec::new();
    for &(t, id, b) in offers {
        out.extend(link.advance(t));
        link.offer(t, id, b).unwrap();
    }
    out.extend(link.finish(t_end).unwrap());
    out
}

fn by_id(out: &[Outcome]) -> HashMap<u64, Outcome> {
    out.iter().map(|o| (o.id, *o)).collect()
}

// ---------------------------------------------------------------- airtime

#[test]
fn airtime_is_frame_bits_over_bitrate() {
    // 10 bytes + 4 overhead = 14 bytes = 112 bits at 1000 bps.
    let l = AcousticLink::new(&rated(1000.0, 4, 0, None), 0).unwrap();
    let s = l.shape(10);
    assert_eq!(s.packets, 1);
    assert_eq!(s.air_bits, 112);
    assert_eq!(s.airtime, ms(112));
}

#[test]
fn airtime_pads_to_the_minimum_frame() {
    // WHOI rate 0: anything up to 32 bytes is one 32-byte frame, 3.2 s at 80 bps.
    let l = AcousticLink::new(&rated(80.0, 0, 32, Some(32)), 0).unwrap();
    for b in [0, 1, 20, 32] {
        assert_eq!(l.airtime(b), ms(3200), "{b} bytes");
        assert_eq!(l.shape(b).air_bits, 256);
    }
    // Overhead counts towards the minimum: 30 + 4 = 34 > 32.
    let l = AcousticLink::new(&rated(80.0, 4, 32, None), 0).unwrap();
    assert_eq!(l.airtime(28), ms(3200));
    assert_eq!(l.airtime(30), ms(3400));
}

#[test]
fn airtime_fragments_with_overhead_on_every_packet() {
    // max 64, overhead 2: 150 bytes = 64 + 64 + 22 → (66 + 66 + 24) bytes = 1248 bits.
    let l = AcousticLink::new(&rated(1000.0, 2, 0, Some(64)), 0).unwrap();
    let s = l.shape(150);
    assert_eq!(s.packets, 3);
    assert_eq!(s.air_bits, 1248);
    assert_eq!(s.airtime, ms(1248));
    // Boundaries: exactly max is one packet, one more is two.
    assert_eq!(l.shape(64).packets, 1);
    assert_eq!(l.shape(65).packets, 2);
    assert_eq!(l.shape(65).air_bits, (66 + 3) * 8);
    // An empty message is still one packet.
    assert_eq!(l.shape(0).packets, 1);
    assert_eq!(l.shape(0).air_bits, 16);
}

#[test]
fn airtime_fragments_are_padded_too() {
    // min frame 32 applies to the short last fragment: 40 bytes = 32 + 8 → 2 × 32 bytes.
    let l = AcousticLink::new(&rated(80.0, 0, 32, Some(32)), 0).unwrap();
    assert_eq!(l.shape(40).packets, 2);
    assert_eq!(l.airtime(40), ms(6400));
}

#[test]
fn airtime_adds_the_guard_per_packet() {
    let cfg = LinkConfig {
        guard_s: 0.25,
        ..rated(1000.0, 0, 0, Some(10))
    };
    let l = AcousticLink::new(&cfg, 0).unwrap();
    // 25 bytes = 3 packets (10 + 10 + 5) = 200 bits = 200 ms, plus 3 × 250 ms of guard.
    assert_eq!(l.airtime(25), ms(200 + 750));
    // Unlimited rate: only the guard remains.
    let cfg = LinkConfig {
        guard_s: 0.25,
        ..LinkConfig::default()
    };
    let l = AcousticLink::new(&cfg, 0).unwrap();
    assert_eq!(l.airtime(1000), ms(250));
}

#[test]
fn unlimited_rate_has_zero_airtime() {
    let l = AcousticLink::new(&LinkConfig::default(), 0).unwrap();
    assert_eq!(l.airtime(1_000_000), SimTime::ZERO);
    assert_eq!(l.shape(40).air_bits, 320);
    assert_eq!(l.lookahead(), SimTime::ZERO);
}

// ---------------------------------------------------------------- queueing

#[test]
fn fifo_keeps_order_and_drops_on_overflow() {
    // 125 bytes at 1000 bps = 1 s per message; two may wait.
    let cfg = LinkConfig {
        queue: QueuePolicy::Fifo { capacity: Some(2) },
        ..rated(1000.0, 0, 0, None)
    };
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    let offers: Vec<_> = (0..5).map(|i| (ms(10 * i), i, 125)).collect();
    let out = by_id(&run(&mut l, &offers, secs(10.0)));
    assert_eq!(out.len(), 5);
    // 0 starts at once; 1 and 2 wait and go in order; 3 and 4 overflow.
    assert_eq!(out[&0].tx_start, Some(ms(0)));
    assert_eq!(out[&1].tx_start, Some(ms(1000)));
    assert_eq!(out[&2].tx_start, Some(ms(2000)));
    for id in [3, 4] {
        assert_eq!(out[&id].fate, Fate::QueueDropped(DropCause::Overflow));
        assert_eq!(out[&id].tx_start, None);
    }
    let s = l.stats();
    assert_eq!((s.offered, s.sent, s.delivered), (5, 3, 3));
    assert_eq!(s.queue_dropped.overflow, 2);
    assert_eq!(s.queue_dropped.total, 2);
    assert_eq!(s.queue_dropped.replaced, 0);
}

#[test]
fn fifo_frees_room_as_transmissions_start() {
    let cfg = LinkConfig {
        queue: QueuePolicy::Fifo { capacity: Some(1) },
        ..rated(1000.0, 0, 0, None)
    };
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    // 0 on air [0,1); 1 waits; at 1.0 s message 1 starts so 2 may wait again.
    let out = by_id(&run(
        &mut l,
        &[(ms(0), 0, 125), (ms(1), 1, 125), (ms(1000), 2, 125)],
        secs(10.0),
    ));
    assert_eq!(out[&1].tx_start, Some(ms(1000)));
    assert_eq!(out[&2].tx_start, Some(ms(2000)));
    assert_eq!(l.stats().queue_dropped.total, 0);
}

#[test]
fn fifo_capacity_zero_only_sends_on_an_idle_channel() {
    let cfg = LinkConfig {
        queue: QueuePolicy::Fifo { capacity: Some(0) },
        ..rated(1000.0, 0, 0, None)
    };
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    let out = by_id(&run(
        &mut l,
        &[(ms(0), 0, 125), (ms(500), 1, 125), (ms(1000), 2, 125)],
        secs(10.0),
    ));
    assert_eq!(out[&0].tx_start, Some(ms(0)));
    assert_eq!(out[&1].fate, Fate::QueueDropped(DropCause::Overflow));
    assert_eq!(out[&2].tx_start, Some(ms(1000)));
}

#[test]
fn keep_latest_replaces_the_waiting_message() {
    let cfg = LinkConfig {
        queue: QueuePolicy::KeepLatest,
        ..rated(1000.0, 0, 0, None)
    };
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    let offers: Vec<_> = (0..5).map(|i| (ms(100 * i), i, 125)).collect();
    let out = by_id(&run(&mut l, &offers, secs(10.0)));
    assert_eq!(out[&0].tx_start, Some(ms(0)));
    for id in 1..4 {
        assert_eq!(
            out[&id].fate,
            Fate::QueueDropped(DropCause::Replaced),
            "{id}"
        );
    }
    // The newest one goes as soon as the channel frees.
    assert_eq!(out[&4].tx_start, Some(ms(1000)));
    assert_eq!(out[&4].fate, Fate::Delivered { at: ms(2000) });
    let s = l.stats();
    assert_eq!(s.queue_dropped.replaced, 3);
    assert_eq!(s.sent, 2);
}

#[test]
fn a_transmission_due_at_an_offer_instant_starts_first() {
    // Message 1 waits for the channel, which frees at exactly 1 s, when 2 is offered:
    // 1 starts at 1 s (it is not replaced), 2 waits behind it.
    let cfg = LinkConfig {
        queue: QueuePolicy::KeepLatest,
        ..rated(1000.0, 0, 0, None)
    };
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    let out = by_id(&run(
        &mut l,
        &[(ms(0), 0, 125), (ms(500), 1, 125), (ms(1000), 2, 125)],
        secs(10.0),
    ));
    assert_eq!(out[&1].tx_start, Some(ms(1000)));
    assert_eq!(out[&2].tx_start, Some(ms(2000)));
}

#[test]
fn half_duplex_spaces_back_to_back_offers_by_airtime() {
    // 37 bytes + 3 overhead = 320 bits at 463 bps = 0.691144... s each; offered 5 ms apart.
    let cfg = rated(463.0, 3, 0, None);
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    let a = l.airtime(37);
    assert_eq!(
        a,
        SimTime::from_nanos((320.0_f64 / 463.0 * 1e9).round() as u64)
    );
    let offers: Vec<_> = (0..20).map(|i| (ms(5 * i), i, 37)).collect();
    let out = by_id(&run(&mut l, &offers, secs(100.0)));
    for i in 0..20u64 {
        assert_eq!(
            out[&i].tx_start,
            Some(SimTime::from_nanos(i * a.as_nanos())),
            "{i}"
        );
    }
    // The channel was never idle from 0 to the end of the last transmission.
    assert_eq!(l.stats().airtime, SimTime::from_nanos(20 * a.as_nanos()));
}

#[test]
fn next_event_time_is_the_next_queued_start() {
    let mut l = AcousticLink::new(&rated(1000.0, 0, 0, None), 0).unwrap();
    assert_eq!(l.next_event_time(), None);
    l.offer(ms(0), 0, 125).unwrap();
    assert_eq!(l.next_event_time(), None); // on the air, nothing waits
    l.offer(ms(10), 1, 125).unwrap();
    assert_eq!(l.next_event_time(), Some(ms(1000)));
    assert_eq!(l.advance(ms(999)).count(), 1); // only message 0 is decided
    assert_eq!(l.advance(ms(1000)).count(), 1);
    assert_eq!(l.next_event_time(), None);
    assert_eq!(l.busy_until(), ms(2000));
}

// ---------------------------------------------------------------- loss

#[test]
fn bernoulli_loss_rate_within_three_sigma() {
    let p = 0.1;
    let n = 100_000u64;
    let cfg = LinkConfig {
        loss: LossModel::Bernoulli { p },
        ..LinkConfig::default()
    };
    let mut l = AcousticLink::new(&cfg, 7).unwrap();
    for i in 0..n {
        l.offer(ms(i), i, 40).unwrap();
    }
    let lost = l
        .finish(ms(n))
        .unwrap()
        .filter(|o| matches!(o.fate, Fate::Lost(_)))
        .count();
    let sigma = (n as f64 * p * (1.0 - p)).sqrt(); // ≈ 95
    let dev = (lost as f64 - n as f64 * p).abs();
    assert!(
        dev < 3.0 * sigma,
        "lost {lost} of {n}, |dev| {dev:.0} ≥ 3σ = {:.0}",
        3.0 * sigma
    );
    let s = l.stats();
    assert_eq!(s.lost.total, lost as u64);
    assert_eq!(s.lost.bernoulli, lost as u64);
    assert_eq!(s.delivered + s.lost.total, n);
}

#[test]
fn bernoulli_extremes_are_exact() {
    for (p, want_lost) in [(0.0, 0), (1.0, 1000)] {
        let cfg = LinkConfig {
            loss: LossModel::Bernoulli { p },
            ..LinkConfig::default()
        };
        let mut l = AcousticLink::new(&cfg, 1).unwrap();
        for i in 0..1000 {
            l.offer(ms(i), i, 1).unwrap();
        }
        let _ = l.finish(ms(1000)).unwrap();
        assert_eq!(l.stats().lost.total, want_lost, "p = {p}");
    }
}

/// Long-run variance per packet of the Gilbert–Elliott loss indicator: the Bernoulli part
/// m(1−m) plus the chain's autocovariance 2·Δ²·π_g·π_b·λ/(1−λ), with λ = 1 − p_gb − p_bg
/// and Δ = loss_bad − loss_good (Cov(L_i, L_{i+k}) = Δ²·π_g·π_b·λ^k for k ≥ 1).
fn ge_asymptotic_variance(p_gb: f64, p_bg: f64, lg: f64, lb: f64) -> f64 {
    let pb = p_gb / (p_gb + p_bg);
    let pg = 1.0 - pb;
    let m = pg * lg + pb * lb;
    let lambda = 1.0 - p_gb - p_bg;
    let d = lb - lg;
    m * (1.0 - m) + 2.0 * d * d * pg * pb * lambda / (1.0 - lambda)
}

#[test]
fn gilbert_elliott_mean_loss_matches_the_stationary_mixture() {
    let n = 200_000u64;
    for (p_gb, p_bg, lg, lb) in [(0.2, 0.1, 0.03, 0.41), (0.05, 0.3, 0.0, 1.0)] {
        let model = LossModel::GilbertElliott {
            p_gb,
            p_bg,
            loss_good: lg,
            loss_bad: lb,
        };
        let pi_bad = p_gb / (p_gb + p_bg);
        let want = (1.0 - pi_bad) * lg + pi_bad * lb;
        assert!((model.mean_loss() - want).abs() < 1e-12);
        let cfg = LinkConfig {
            loss: model,
            ..LinkConfig::default()
        };
        let mut l = AcousticLink::new(&cfg, 11).unwrap();
        for i in 0..n {
            l.offer(ms(i), i, 40).unwrap();
        }
        let _ = l.finish(ms(n)).unwrap();
        let got = l.stats().lost.total as f64 / n as f64;
        // The draws are correlated through the chain, so the standard error uses the
        // asymptotic variance (e.g. ≈ 0.0013 for the DESERT parameters at n = 200k).
        let se = (ge_asymptotic_variance(p_gb, p_bg, lg, lb) / n as f64).sqrt();
        assert!(
            (got - want).abs() < 4.0 * se,
            "GE({p_gb}, {p_bg}, {lg}, {lb}): loss {got:.4}, want {want:.4} ± {:.4}",
            4.0 * se
        );
    }
}

#[test]
fn gilbert_elliott_losses_come_in_bursts() {
    // loss only in the bad state: the mean run of consecutive losses is 1/p_bg.
    let cfg = LinkConfig {
        loss: LossModel::GilbertElliott {
            p_gb: 0.02,
            p_bg: 0.1,
            loss_good: 0.0,
            loss_bad: 1.0,
        },
        ..LinkConfig::default()
    };
    let mut l = AcousticLink::new(&cfg, 3).unwrap();
    let n = 100_000u64;
    for i in 0..n {
        l.offer(ms(i), i, 1).unwrap();
    }
    let mut out: Vec<_> = l.finish(ms(n)).unwrap().collect();
    out.sort_by_key(|o| o.id);
    let (mut runs, mut lost, mut prev) = (0u64, 0u64, false);
    for o in &out {
        let is_lost = matches!(o.fate, Fate::Lost(LossCause::BadState));
        if is_lost && !prev {
            runs += 1;
        }
        lost += u64::from(is_lost);
        prev = is_lost;
    }
    let mean_run = lost as f64 / runs as f64;
    assert!((mean_run - 10.0).abs() < 1.0, "mean burst {mean_run}");
    assert_eq!(l.stats().lost.good_state, 0);
}

#[test]
fn a_fragmented_message_is_lost_if_any_packet_is() {
    // Each of the 4 packets is lost with p = 0.2: P(message lost) = 1 − 0.8⁴ = 0.5904.
    let cfg = LinkConfig {
        loss: LossModel::Bernoulli { p: 0.2 },
        max_payload_bytes: Some(10),
        ..LinkConfig::default()
    };
    let mut l = AcousticLink::new(&cfg, 5).unwrap();
    let n = 20_000u64;
    for i in 0..n {
        l.offer(ms(i), i, 40).unwrap();
    }
    let _ = l.finish(ms(n)).unwrap();
    let s = l.stats();
    assert_eq!(s.packets, 4 * n);
    let want = 1.0 - 0.8f64.powi(4);
    let sigma = (want * (1.0 - want) / n as f64).sqrt();
    let got = s.lost.total as f64 / n as f64;
    assert!((got - want).abs() < 3.0 * sigma, "{got} vs {want}");
}

// ---------------------------------------------------------------- delays

#[test]
fn every_delay_is_at_least_the_propagation_delay_and_the_lookahead() {
    for p in Preset::ALL {
        let cfg = LinkConfig {
            jitter: Jitter::Uniform { max_s: 0.1 },
            queue: QueuePolicy::Fifo { capacity: None },
            ..p.config()
        };
        let mut l = AcousticLink::new(&cfg, 9).unwrap();
        let prop = l.propagation_delay();
        let look = l.lookahead();
        assert!(look >= prop);
        let offers: Vec<_> = (0..400u64)
            .map(|i| (ms(137 * i), i, (i as usize * 7919) % 300))
            .collect();
        let out = run(&mut l, &offers, secs(1e4));
        let mut delivered = 0;
        for o in out {
            if let Fate::Delivered { at } = o.fate {
                delivered += 1;
                let d = at - o.offered_at;
                assert!(d >= prop && d >= look, "{}: delay {d} < {look}", p.name());
            }
        }
        assert!(delivered > 0, "{}", p.name());
    }
}

#[test]
fn lookahead_is_attained_by_an_empty_message_on_an_idle_channel() {
    for p in Preset::ALL {
        let mut l = AcousticLink::new(&p.config(), 0).unwrap();
        l.offer(ms(5), 1, 0).unwrap();
        let o: Vec<_> = l.finish(secs(100.0)).unwrap().collect();
        assert_eq!(o.len(), 1);
        match o[0].fate {
            Fate::Delivered { at } => {
                assert_eq!(at - ms(5), l.lookahead(), "{}", p.name());
            }
            Fate::Lost(_) => {} // desert-ge may lose it
            f => panic!("{}: {f:?}", p.name()),
        }
    }
}

#[test]
fn propagation_by_range_uses_the_speed_of_sound() {
    let cfg = LinkConfig {
        propagation: Propagation::Range {
            range_m: 1500.0,
            sound_speed_m_s: 1500.0,
        },
        ..LinkConfig::default()
    };
    let l = AcousticLink::new(&cfg, 0).unwrap();
    assert_eq!(l.propagation_delay(), secs(1.0));
    let cfg = LinkConfig {
        propagation: Propagation::Fixed { delay_s: 0.333 },
        ..LinkConfig::default()
    };
    assert_eq!(
        AcousticLink::new(&cfg, 0).unwrap().propagation_delay(),
        ms(333)
    );
}

#[test]
fn jitter_is_bounded_and_varies() {
    let cfg = LinkConfig {
        propagation: Propagation::Fixed { delay_s: 0.5 },
        jitter: Jitter::Uniform { max_s: 0.05 },
        ..LinkConfig::default()
    };
    let mut l = AcousticLink::new(&cfg, 2).unwrap();
    let offers: Vec<_> = (0..2000u64).map(|i| (ms(i), i, 10)).collect();
    let out = run(&mut l, &offers, secs(10.0));
    let d: Vec<u64> = out
        .iter()
        .map(|o| match o.fate {
            Fate::Delivered { at } => (at - o.offered_at).as_nanos(),
            f => panic!("{f:?}"),
        })
        .collect();
    let (lo, hi) = (*d.iter().min().unwrap(), *d.iter().max().unwrap());
    assert!(lo >= 500_000_000 && hi <= 550_000_000, "{lo} {hi}");
    // Spread over the whole interval (2000 uniform draws).
    assert!(lo < 502_000_000 && hi > 548_000_000, "{lo} {hi}");
    // The stats see the same spread.
    let lat = l.stats().latency().unwrap();
    assert_eq!(lat.min, SimTime::from_nanos(lo).as_secs_f64());
    assert_eq!(lat.max, SimTime::from_nanos(hi).as_secs_f64());
    let mean = d.iter().sum::<u64>() as f64 / d.len() as f64 / 1e9;
    assert!((lat.mean - mean).abs() < 1e-9 && (lat.mean - 0.525).abs() < 0.002);
}

// ---------------------------------------------------------------- determinism

fn noisy() -> LinkConfig {
    LinkConfig {
        loss: LossModel::GilbertElliott {
            p_gb: 0.2,
            p_bg: 0.1,
            loss_good: 0.03,
            loss_bad: 0.41,
        },
        jitter: Jitter::Uniform { max_s: 0.02 },
        queue: QueuePolicy::KeepLatest,
        ..rated(5000.0, 4, 16, Some(64))
    }
}

fn noisy_run(seed: u64) -> Vec<Outcome> {
    let mut l = AcousticLink::new(&noisy(), seed).unwrap();
    let offers: Vec<_> = (0..3000u64)
        .map(|i| (ms(5 * i), i, 40 + (i % 50) as usize))
        .collect();
    run(&mut l, &offers, secs(20.0))
}

#[test]
fn same_seed_same_decisions_different_seed_different() {
    let a = noisy_run(42);
    assert_eq!(a, noisy_run(42));
    let b = noisy_run(43);
    assert_eq!(a.len(), b.len());
    assert_ne!(a, b);
}

#[test]
fn decisions_do_not_depend_on_how_often_advance_is_called() {
    let offers: Vec<_> = (0..500u64).map(|i| (ms(7 * i), i, 30)).collect();
    let mut a = AcousticLink::new(&noisy(), 1).unwrap();
    let mut out_a = run(&mut a, &offers, secs(10.0));
    // The same offers with an advance every millisecond in between.
    let mut b = AcousticLink::new(&noisy(), 1).unwrap();
    let mut out_b = Vec::new();
    let mut t = 0;
    for &(to, id, bytes) in &offers {
        while ms(t) < to {
            out_b.extend(b.advance(ms(t)));
            t += 1;
        }
        b.offer(to, id, bytes).unwrap();
    }
    out_b.extend(b.finish(secs(10.0)).unwrap());
    out_a.sort_by_key(|o| o.id);
    out_b.sort_by_key(|o| o.id);
    assert_eq!(out_a, out_b);
    assert_eq!(a.stats(), b.stats());
}

// ---------------------------------------------------------------- API errors and finish

#[test]
fn time_must_not_go_backwards() {
    let mut l = AcousticLink::new(&LinkConfig::default(), 0).unwrap();
    l.offer(ms(10), 0, 1).unwrap();
    l.offer(ms(10), 1, 1).unwrap(); // equal is fine
    let e = l.offer(ms(9), 2, 1).unwrap_err();
    assert_eq!(
        e,
        ChannelError::TimeWentBackwards {
            t: ms(9),
            now: ms(10)
        }
    );
    let _ = l.advance(ms(20)).count();
    assert!(l.offer(ms(15), 3, 1).is_err());
    assert!(l.finish(ms(19)).is_err());
    assert_eq!(l.finish(ms(20)).unwrap().count(), 0);
    assert_eq!(l.offer(ms(30), 4, 1).unwrap_err(), ChannelError::Finished);
    assert_eq!(l.stats().offered, 2);
}

#[test]
fn finish_marks_queued_messages_unsent_and_counts_late_arrivals() {
    // 1 s per message, 0.667 s propagation; FIFO unbounded.
    let cfg = LinkConfig {
        propagation: Propagation::Range {
            range_m: 1000.0,
            sound_speed_m_s: 1500.0,
        },
        ..rated(1000.0, 0, 0, None)
    };
    let mut l = AcousticLink::new(&cfg, 0).unwrap();
    for i in 0..5 {
        l.offer(ms(0), i, 125).unwrap();
    }
    // At 2.5 s: 0 arrived at 1.667; 1 arrives at 2.667 (in flight); 2 started at 2.0 and
    // arrives at 3.667 (in flight); 3 and 4 never started.
    let out = by_id(&l.finish(ms(2500)).unwrap().collect::<Vec<_>>());
    assert_eq!(out.len(), 5);
    assert_eq!(out[&3].fate, Fate::Unsent);
    assert_eq!(out[&4].fate, Fate::Unsent);
    let s = l.stats();
    assert_eq!((s.sent, s.delivered, s.unsent, s.in_flight), (3, 3, 2, 2));
    assert_eq!(s.offered, s.sent + s.queue_dropped.total + s.unsent);
}

// ---------------------------------------------------------------- stats

#[test]
fn summary_rates_and_peak_window() {
    // 250 bytes = 2000 bits at 1000 bps = 2 s, started at 0.5 s: windows [0,1), [1,2),
    // [2,3) get 500, 1000 and 500 bits.
    let mut l = AcousticLink::new(&rated(1000.0, 0, 0, None), 0).unwrap();
    l.offer(ms(500), 0, 250).unwrap();
    let _ = l.finish(secs(10.0)).unwrap().count();
    let r = l.stats().summary(secs(10.0));
    assert_eq!(r.stats.air_bits, 2000);
    assert!((r.utilisation - 0.2).abs() < 1e-12);
    assert!((r.mean_bps - 200.0).abs() < 1e-9);
    assert!((r.peak_bps_1s - 1000.0).abs() < 1e-9, "{}", r.peak_bps_1s);
    let lat = r.latency_s.unwrap();
    assert_eq!((lat.min, lat.mean, lat.max), (2.0, 2.0, 2.0));

    // Shorter transmissions in one window add up; a later busier window wins.
    let mut l = AcousticLink::new(&rated(1000.0, 0, 0, None), 0).unwrap();
    l.offer(ms(0), 0, 50).unwrap(); // 400 bits in [0, 0.4)
    l.offer(ms(1100), 1, 50).unwrap(); // 400 bits in [1.1, 1.5)
    l.offer(ms(1600), 2, 25).unwrap(); // 200 bits in [1.6, 1.8)
    l.offer(ms(1900), 3, 25).unwrap(); // 200 bits in [1.9, 2.1): 100 + 100
    let _ = l.finish(secs(3.0)).unwrap().count();
    assert!((l.stats().peak_bps_1s() - 700.0).abs() < 1e-9);
}

#[test]
fn peak_never_exceeds_the_bitrate_under_saturation() {
    let mut l = AcousticLink::new(&rated(463.0, 3, 0, Some(64)), 0).unwrap();
    for i in 0..4000u64 {
        l.offer(ms(5 * i), i, 40).unwrap();
    }
    let _ = l.finish(secs(20.0)).unwrap().count();
    let r = l.stats().summary(secs(20.0));
    assert!(r.peak_bps_1s <= 463.0 + 1e-3, "{}", r.peak_bps_1s);
    assert!(r.peak_bps_1s > 450.0, "{}", r.peak_bps_1s);
    assert!(
        r.utilisation > 0.99 && r.utilisation < 1.05,
        "{}",
        r.utilisation
    );
}

#[test]
fn ideal_link_peak_counts_instant_bits_in_their_window() {
    let mut l = AcousticLink::new(&LinkConfig::default(), 0).unwrap();
    for i in 0..10u64 {
        l.offer(ms(100 * i), i, 10).unwrap(); // all in [0, 1)
    }
    l.offer(ms(1500), 10, 10).unwrap();
    let _ = l.finish(secs(2.0)).unwrap().count();
    assert_eq!(l.stats().peak_bps_1s(), 800.0);
    assert_eq!(l.stats().latency().unwrap().max, 0.0);
}

#[test]
fn report_serialises_with_the_agreed_keys() {
    let mut l = AcousticLink::new(&noisy(), 0).unwrap();
    for i in 0..100u64 {
        l.offer(ms(5 * i), i, 40).unwrap();
    }
    let _ = l.finish(secs(1.0)).unwrap().count();
    let v = serde_json::to_value(l.stats().summary(secs(1.0))).unwrap();
    for k in [
        "offered",
        "sent",
        "lost",
        "queue_dropped",
        "delivered",
        "payload_bytes",
        "air_bits",
        "airtime_s",
        "utilisation",
        "mean_bps",
        "peak_bps_1s",
        "latency_s",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert!(v["lost"]["total"].is_u64());
    assert!(v["queue_dropped"]["replaced"].is_u64());
    assert!(v["airtime_s"].is_f64());
    assert!(v["latency_s"]["mean"].is_f64());
    // Nothing delivered: latency is null.
    let empty = LinkStats::default().summary(SimTime::ZERO);
    let v = serde_json::to_value(&empty).unwrap();
    assert!(v["latency_s"].is_null());
    assert_eq!(v["utilisation"], 0.0);
}

// ---------------------------------------------------------------- config

#[test]
fn validation_names_the_field_and_the_range() {
    let bad = LinkConfig {
        loss: LossModel::Bernoulli { p: 1.5 },
        ..LinkConfig::default()
    };
    assert_eq!(
        bad.validate("links.actuator").unwrap_err().to_string(),
        "links.actuator.loss.p: must be in [0, 1], got 1.5"
    );
    let ge = |p_gb, p_bg, loss_good, loss_bad| LossModel::GilbertElliott {
        p_gb,
        p_bg,
        loss_good,
        loss_bad,
    };
    let cases: Vec<(LinkConfig, &str)> =
        vec![
        (
            LinkConfig {
                propagation: Propagation::Fixed { delay_s: -1.0 },
                ..LinkConfig::default()
            },
            "links.sensor.propagation.delay_s: must be in [0, 100], got -1",
        ),
        (
            LinkConfig {
                propagation: Propagation::Fixed { delay_s: f64::NAN },
                ..LinkConfig::default()
            },
            "links.sensor.propagation.delay_s: must be in [0, 100], got NaN",
        ),
        (
            LinkConfig {
                propagation: Propagation::Range {
                    range_m: 1000.0,
                    sound_speed_m_s: 343.0,
                },
                ..LinkConfig::default()
            },
            "links.sensor.propagation.sound_speed_m_s: must be in [1400, 1600], got 343",
        ),
        (
            LinkConfig {
                propagation: Propagation::Range {
                    range_m: -5.0,
                    sound_speed_m_s: 1500.0,
                },
                ..LinkConfig::default()
            },
            "links.sensor.propagation.range_m: must be in [0, 100000], got -5",
        ),
        (
            LinkConfig {
                bitrate_bps: Some(0.0),
                ..LinkConfig::default()
            },
            "links.sensor.bitrate_bps: must be in (0, 1000000000] (omit it for unlimited), got 0",
        ),
        (
            LinkConfig {
                max_payload_bytes: Some(0),
                ..LinkConfig::default()
            },
            "links.sensor.max_payload_bytes: must be in [1, 1048576], got 0",
        ),
        (
            LinkConfig {
                min_frame_bytes: 1 << 21,
                ..LinkConfig::default()
            },
            "links.sensor.min_frame_bytes: must be in [0, 1048576], got 2097152",
        ),
        (
            LinkConfig {
                frame_overhead_bytes: 1 << 21,
                ..LinkConfig::default()
            },
            "links.sensor.frame_overhead_bytes: must be in [0, 1048576], got 2097152",
        ),
        (
            LinkConfig {
                guard_s: -0.1,
                ..LinkConfig::default()
            },
            "links.sensor.guard_s: must be in [0, 60], got -0.1",
        ),
        (
            LinkConfig {
                jitter: Jitter::Uniform { max_s: f64::INFINITY },
                ..LinkConfig::default()
            },
            "links.sensor.jitter.max_s: must be in [0, 100], got inf",
        ),
        (
            LinkConfig {
                loss: ge(1.2, 0.1, 0.0, 0.5),
                ..LinkConfig::default()
            },
            "links.sensor.loss.p_gb: must be in [0, 1], got 1.2",
        ),
        (
            LinkConfig {
                loss: ge(0.2, -0.1, 0.0, 0.5),
                ..LinkConfig::default()
            },
            "links.sensor.loss.p_bg: must be in [0, 1], got -0.1",
        ),
        (
            LinkConfig {
                loss: ge(0.2, 0.1, 2.0, 0.5),
                ..LinkConfig::default()
            },
            "links.sensor.loss.loss_good: must be in [0, 1], got 2",
        ),
        (
            LinkConfig {
                loss: ge(0.2, 0.1, 0.0, f64::NAN),
                ..LinkConfig::default()
            },
            "links.sensor.loss.loss_bad: must be in [0, 1], got NaN",
        ),
    ];
    for (cfg, want) in cases {
        let e = cfg.validate("links.sensor").unwrap_err();
        assert_eq!(e.to_string(), want);
        // The model refuses it too, without panicking.
        assert!(AcousticLink::new(&cfg, 0).is_err());
    }
    // No prefix: the bare field path.
    assert_eq!(
        bad.validate("").unwrap_err().to_string(),
        "loss.p: must be in [0, 1], got 1.5"
    );
}

const EXAMPLE_TOML: &str = r#"
bitrate_bps = 80
frame_overhead_bytes = 0
min_frame_bytes = 32
max_payload_bytes = 32
guard_s = 0.0
propagation = { kind = "range", range_m = 1000 }
queue = { kind = "keep_latest" }
jitter = { kind = "uniform", max_s = 0.05 }
loss = { kind = "gilbert_elliott", p_gb = 0.2, p_bg = 0.1, loss_good = 0.03, loss_bad = 0.41 }
"#;

#[test]
fn toml_example_parses() {
    let c = LinkConfig::from_toml_str(EXAMPLE_TOML, "links.actuator").unwrap();
    assert_eq!(c.bitrate_bps, Some(80.0));
    assert_eq!(
        c.propagation,
        Propagation::Range {
            range_m: 1000.0,
            sound_speed_m_s: 1500.0
        }
    );
    assert_eq!(c.queue, QueuePolicy::KeepLatest);
    assert!(matches!(c.loss, LossModel::GilbertElliott { p_bg, .. } if p_bg == 0.1));
    // An empty table is the ideal link; the TOML form round-trips.
    assert_eq!(
        LinkConfig::from_toml_str("", "l").unwrap(),
        LinkConfig::default()
    );
    for p in Preset::ALL {
        let s = toml::to_string(&p.config()).unwrap();
        assert_eq!(
            LinkConfig::from_toml_str(&s, p.name()).unwrap(),
            p.config(),
            "{s}"
        );
    }
    let c = LinkConfig::from_toml_str("queue = { kind = \"fifo\", capacity = 8 }", "l").unwrap();
    assert_eq!(c.queue, QueuePolicy::Fifo { capacity: Some(8) });
}

#[test]
fn toml_rejects_unknown_fields_and_bad_values() {
    for (src, needle) in [
        ("bitrate = 80", "bitrate"),
        ("loss = { kind = \"bernoulli\", p = 0.1, q = 2 }", "q"),
        ("loss = { kind = \"bursty\" }", "bursty"),
        (
            "queue = { kind = \"keep_latest\", capacity = 3 }",
            "capacity",
        ),
        ("propagation = { kind = \"fixed\" }", "delay_s"),
        ("min_frame_bytes = -1", "min_frame_bytes"),
    ] {
        let e = LinkConfig::from_toml_str(src, "links.sensor").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, ChannelError::Parse { .. }), "{src}: {msg}");
        assert!(msg.starts_with("links.sensor: "), "{msg}");
        assert!(msg.contains(needle), "{src}: {msg}");
    }
    let e = LinkConfig::from_toml_str("loss = { kind = \"bernoulli\", p = 1.5 }", "links.actuator")
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "links.actuator.loss.p: must be in [0, 1], got 1.5"
    );
}

// ---------------------------------------------------------------- presets

#[test]
fn presets_all_validate_and_resolve_by_name() {
    assert_eq!(preset_names().len(), Preset::ALL.len());
    for (name, p) in preset_names().iter().zip(Preset::ALL) {
        assert_eq!(p.name(), *name);
        let cfg = preset(name).unwrap();
        assert_eq!(cfg, p.config());
        cfg.validate(&format!("presets.{name}")).unwrap();
        AcousticLink::new(&cfg, 0).unwrap();
        // serde uses the same names.
        assert_eq!(serde_json::to_value(p).unwrap(), *name);
    }
    let e = preset("whoi").unwrap_err();
    assert!(e.to_string().contains("whoi-fsk80"), "{e}");
}

#[test]
fn preset_numbers_match_the_facts() {
    let link = |n| AcousticLink::new(&preset(n).unwrap(), 0).unwrap();
    let one_km = SimTime::from_nanos(666_666_667);
    // ideal: nothing at all.
    let l = link("ideal");
    assert_eq!(
        (l.lookahead(), l.airtime(40)),
        (SimTime::ZERO, SimTime::ZERO)
    );
    // WHOI rate 0: one 32-byte frame ≈ 3.2 s at 80 bps.
    let l = link("whoi-fsk80");
    assert_eq!(l.airtime(32), ms(3200));
    assert_eq!(l.propagation_delay(), one_km);
    assert_eq!(l.lookahead(), ms(3200) + one_km);
    // WHOI rate 5: 256-byte frames, up to 8 per packet, at 5000 bps.
    let l = link("whoi-psk5000");
    assert_eq!(l.airtime(40), SimTime::from_nanos(409_600_000));
    assert_eq!(l.shape(2048).packets, 1);
    assert_eq!(l.shape(2049).packets, 2);
    // Nanomodem: 463 bps, 64-byte messages.
    let l = link("nanomodem");
    assert_eq!(l.shape(64).packets, 1);
    assert_eq!(l.shape(65).packets, 2);
    assert_eq!(
        l.airtime(40),
        SimTime::from_nanos((320.0_f64 / 463.0 * 1e9).round() as u64)
    );
    // Sonardyne at 9000 bps.
    assert_eq!(link("sonardyne-9000").airtime(45), ms(40));
    // DESERT GE: mean loss 1/3·0.03 + 2/3·0.41.
    let m = preset("desert-ge").unwrap().loss.mean_loss();
    assert!((m - (0.03 / 3.0 + 0.82 / 3.0)).abs() < 1e-12 && (0.2..=0.4).contains(&m));
}

// ---------------------------------------------------------------- properties

mod props {
    use super::*;
    use proptest::prelude::*;

    fn arb_config() -> impl Strategy<Value = LinkConfig> {
        let rate = prop_oneof![Just(None), (50.0f64..20_000.0).prop_map(Some)];
        let queue = prop_oneof![
            Just(QueuePolicy::KeepLatest),
            Just(QueuePolicy::Fifo { capacity: None }),
            (0usize..4).prop_map(|c| QueuePolicy::Fifo { capacity: Some(c) }),
        ];
        let jitter = prop_oneof![
            Just(Jitter::None),
            (0.0f64..0.5).prop_map(|max_s| Jitter::Uniform { max_s }),
        ];
        let loss = prop_oneof![
            Just(LossModel::None),
            (0.0f64..=1.0).prop_map(|p| LossModel::Bernoulli { p }),
            (0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0).prop_map(
                |(p_gb, p_bg, loss_good, loss_bad)| LossModel::GilbertElliott {
                    p_gb,
                    p_bg,
                    loss_good,
                    loss_bad
                }
            ),
        ];
        (
            0.0f64..3.0,
            rate,
            0usize..16,
            0usize..64,
            prop::option::of(1usize..80),
            prop_oneof![Just(0.0), 0.0f64..0.2],
            queue,
            jitter,
            loss,
        )
            .prop_map(
                |(delay_s, bitrate_bps, oh, minf, maxp, guard_s, queue, jitter, loss)| LinkConfig {
                    propagation: Propagation::Fixed { delay_s },
                    bitrate_bps,
                    frame_overhead_bytes: oh,
                    min_frame_bytes: minf,
                    max_payload_bytes: maxp,
                    guard_s,
                    queue,
                    jitter,
                    loss,
                    power: None,
                    phy: None,
                },
            )
    }

    /// Offers as (gap ms, bytes, advance-before?).
    fn arb_offers() -> impl Strategy<Value = Vec<(u64, usize, bool)>> {
        prop::collection::vec((0u64..400, 0usize..200, any::<bool>()), 0..120)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn every_message_gets_exactly_one_consistent_outcome(
            cfg in arb_config(),
            offers in arb_offers(),
            seed in any::<u64>(),
            tail_ms in 0u64..20_000,
        ) {
            let mut l = AcousticLink::new(&cfg, seed).unwrap();
            let mut out = Vec::new();
            let mut t = 0u64;
            let mut sizes = HashMap::new();
            for (i, &(gap, bytes, adv)) in offers.iter().enumerate() {
                t += gap;
                if adv {
                    out.extend(l.advance(ms(t)));
                }
                l.offer(ms(t), i as u64, bytes).unwrap();
                sizes.insert(i as u64, bytes);
            }
            let t_end = ms(t + tail_ms);
            out.extend(l.finish(t_end).unwrap());

            // Exactly one outcome per offered message; none twice.
            prop_assert_eq!(out.len(), offers.len());
            let mut seen = std::collections::HashSet::new();
            for o in &out {
                prop_assert!(seen.insert(o.id), "id {} twice", o.id);
            }

            let prop = l.propagation_delay();
            let look = l.lookahead();
            let mut txs: Vec<(SimTime, SimTime)> = Vec::new();
            for o in &out {
                let air = l.airtime(sizes[&o.id]);
                match (o.fate, o.tx_start) {
                    (Fate::Delivered { at }, Some(s)) => {
                        prop_assert!(s >= o.offered_at);
                        // Not delivered before it was (fully) sent and propagated.
                        prop_assert!(at >= s + air + prop);
                        prop_assert!(at - o.offered_at >= look);
                        txs.push((s, s + air));
                    }
                    (Fate::Lost(_), Some(s)) => {
                        prop_assert!(s >= o.offered_at);
                        txs.push((s, s + air));
                    }
                    (Fate::QueueDropped(_) | Fate::Unsent, None) => {}
                    (f, s) => prop_assert!(false, "fate {:?} with tx_start {:?}", f, s),
                }
                if let Some(s) = o.tx_start {
                    prop_assert!(s <= t_end);
                }
            }
            // Half-duplex: transmissions never overlap.
            txs.sort();
            for w in txs.windows(2) {
                prop_assert!(w[1].0 >= w[0].1, "{:?} overlaps {:?}", w[0], w[1]);
            }
            let s = l.stats();
            prop_assert_eq!(s.offered, offers.len() as u64);
            prop_assert_eq!(s.offered, s.sent + s.queue_dropped.total + s.unsent);
            prop_assert_eq!(s.sent, s.lost.total + s.delivered);
            prop_assert_eq!(s.sent, txs.len() as u64);
            prop_assert!(s.in_flight <= s.delivered);
            if let QueuePolicy::KeepLatest = cfg.queue {
                prop_assert_eq!(s.queue_dropped.overflow, 0);
                prop_assert!(s.unsent <= 1);
            }
        }
    }
}

#[test]
fn toml_rejects_extra_keys_on_field_less_kinds() {
    for src in [
        "loss = { kind = \"none\", p = 0.1 }",
        "jitter = { kind = \"none\", max_s = 0.1 }",
        "queue = { kind = \"keep_latest\", capacity = 3 }",
    ] {
        let e = LinkConfig::from_toml_str(src, "l").unwrap_err();
        assert!(matches!(e, ChannelError::Parse { .. }), "{src}: {e}");
    }
    let c = LinkConfig::from_toml_str(
        "loss = { kind = \"none\" }\njitter = { kind = \"none\" }",
        "l",
    )
    .unwrap();
    assert_eq!((c.loss, c.jitter), (LossModel::None, Jitter::None));
}
