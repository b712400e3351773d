//! The slowest bit rate at which a run's actuator traffic fits a link.
//!
//! # Definitions
//!
//! The traffic is the run's sequence of offers to the actuator link: the trigger's event
//! times `t_1 < … < t_n` (one [`ActuatorCommand`](murmur_common::wire::ActuatorCommand)
//! of `P` = 41 payload bytes each). On a link with frame overhead, minimum frame, maximum
//! payload and guard time, one message is sent as `k` packets carrying `B` bits on the
//! air in all (both from the channel model's own [`AcousticLink::shape`], so
//! fragmentation, header bytes and padding are exactly the channel's), and at bit rate
//! `R` it holds the channel for
//!
//! ```text
//! A(R) = B / R + k · guard_s
//! ```
//!
//! The link is a work-conserving half-duplex server: one message on the air at a time,
//! the next one starting as soon as the channel is free. Two figures follow, both exact
//! closed forms (the smallest `R` satisfying a condition monotone in `R`):
//!
//! - **No queueing** ([`no_queue_bps`]): the smallest `R` at which every message starts
//!   transmitting the moment it is offered, i.e. each transmission ends no later than the
//!   next offer: `A(R) ≤ t_{i+1} − t_i` for every `i`. With the shortest gap
//!   `g_min = min_i (t_{i+1} − t_i)`: `R = B / (g_min − k · guard_s)`. The queue policy
//!   never acts at or above this rate, so the figure holds for FIFO and keep-latest alike,
//!   and no command is ever delayed by the modem.
//! - **Stable backlog** ([`stable_bps`]): the smallest `R` at which the backlog of an
//!   unbounded FIFO fed with this traffic does not grow without bound when the run's
//!   pattern of offers repeats: `t_1 … t_{n−1}` replayed with period `t_n − t_1` (so `t_n`
//!   opens the next repetition, and the pattern's own gaps are all there is). The work
//!   offered per period may not exceed the period, `(n − 1) · A(R) ≤ t_n − t_1`, i.e.
//!   `A(R)` at most the mean gap `ḡ = (t_n − t_1) / (n − 1)` (the summary's mean
//!   inter-event time): `R = B / (ḡ − k · guard_s)`. Below it the backlog grows by
//!   `(n − 1) · A(R) − (t_n − t_1)` every period; at or above it, it stays bounded
//!   (commands may still wait behind bursts, so this is a necessary rate, not a latency
//!   guarantee).
//!
//! Since `ḡ ≥ g_min`, the stable-backlog rate never exceeds the no-queueing rate. Both are
//! `0` with fewer than two messages (nothing can wait), and `None` when no bit rate
//! suffices: the guard time alone is at least the gap (or two offers share an instant).
//!
//! Both are open-loop figures of the traffic that one run produced: a slower link would
//! delay the commands, change the trajectory, and so change the traffic itself.

use murmur_common::channel::{AcousticLink, ChannelError, LinkConfig};
use murmur_common::time::NANOS_PER_SEC;

/// The on-air shape of one message on a link, independent of the bit rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MessageShape {
    /// Bits on the air per message, framing and padding included (`B`).
    pub air_bits: u64,
    /// Packets per message (`k`).
    pub packets: u64,
    /// Guard time per packet, seconds.
    pub guard_s: f64,
}

impl MessageShape {
    /// The shape of a `payload_bytes` message on the link `cfg` (its bit rate is
    /// ignored), computed by the channel model itself.
    pub fn of(cfg: &LinkConfig, payload_bytes: usize) -> Result<Self, ChannelError> {
        let link = AcousticLink::new(cfg, 0)?;
        let shape = link.shape(payload_bytes);
        Ok(Self {
            air_bits: shape.air_bits,
            packets: shape.packets,
            guard_s: cfg.guard_s,
        })
    }

    /// Guard time of one message, seconds (`k · guard_s`).
    pub fn guard_total_s(&self) -> f64 {
        self.packets as f64 * self.guard_s
    }

    /// Airtime of one message at `bps`, seconds (`A(R)`).
    pub fn airtime_s(&self, bps: f64) -> f64 {
        self.air_bits as f64 / bps + self.guard_total_s()
    }

    /// The rate at which one message's airtime is exactly `budget_s`, if positive.
    fn rate_for(&self, budget_s: f64) -> Option<f64> {
        let spare = budget_s - self.guard_total_s();
        (spare > 0.0).then(|| self.air_bits as f64 / spare)
    }
}

fn gaps(times_ns: &[u64]) -> impl Iterator<Item = u64> + '_ {
    times_ns.windows(2).map(|w| w[1].saturating_sub(w[0]))
}

/// The no-queueing rate of offers at `times_ns` (sorted, nanoseconds): see the module
/// docs. `Some(0.0)` with fewer than two offers; `None` if no rate suffices.
pub fn no_queue_bps(times_ns: &[u64], shape: &MessageShape) -> Option<f64> {
    match gaps(times_ns).min() {
        None => Some(0.0),
        Some(g) => shape.rate_for(g as f64 / NANOS_PER_SEC as f64),
    }
}

/// The stable-backlog rate of offers at `times_ns` (sorted, nanoseconds): see the module
/// docs. `Some(0.0)` with fewer than two offers; `None` if no rate suffices.
pub fn stable_bps(times_ns: &[u64], shape: &MessageShape) -> Option<f64> {
    match (times_ns.first(), times_ns.last()) {
        (Some(first), Some(last)) if times_ns.len() >= 2 => {
            let mean_gap =
                (last - first) as f64 / NANOS_PER_SEC as f64 / (times_ns.len() - 1) as f64;
            shape.rate_for(mean_gap)
        }
        _ => Some(0.0),
    }
}

/// Both slowest fitting rates of one run's actuator traffic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitRates {
    /// The no-queueing rate, bits per second (`None`: no rate suffices).
    pub no_queue_bps: Option<f64>,
    /// The stable-backlog rate, bits per second (`None`: no rate suffices).
    pub stable_bps: Option<f64>,
}

/// Both rates for offers at `times_ns` (sorted) on a link of `shape`.
pub fn fit_rates(times_ns: &[u64], shape: &MessageShape) -> FitRates {
    FitRates {
        no_queue_bps: no_queue_bps(times_ns, shape),
        stable_bps: stable_bps(times_ns, shape),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use murmur_common::channel::{preset, QueuePolicy};
    use murmur_common::time::SimTime;
    use murmur_common::wire::ActuatorCommand;

    const MS: u64 = 1_000_000;

    /// A hand-made send sequence: a burst at 5 ms spacing, then sparse sends.
    fn sends() -> Vec<u64> {
        vec![0, 5 * MS, 10 * MS, 40 * MS, 100 * MS, 300 * MS, 1000 * MS]
    }

    fn ideal_shape() -> MessageShape {
        MessageShape::of(&preset("ideal").unwrap(), ActuatorCommand::ENCODED_LEN).unwrap()
    }

    #[test]
    fn by_hand_on_the_ideal_link() {
        let s = ideal_shape();
        assert_eq!((s.air_bits, s.packets), (41 * 8, 1));
        let r = fit_rates(&sends(), &s);
        // Shortest gap 5 ms: 328 bits / 0.005 s.
        assert!((r.no_queue_bps.unwrap() - 65_600.0).abs() < 1e-6);
        // Mean gap 1 s / 6: 6 × 328 bits per second.
        assert!((r.stable_bps.unwrap() - 1968.0).abs() < 1e-9);
    }

    #[test]
    fn framing_and_guard_from_the_channel() {
        // whoi-fsk80: 41 bytes → two 32-byte packets (padded), 512 bits.
        let mut cfg = preset("whoi-fsk80").unwrap();
        cfg.guard_s = 0.001;
        let s = MessageShape::of(&cfg, ActuatorCommand::ENCODED_LEN).unwrap();
        assert_eq!((s.air_bits, s.packets), (512, 2));
        // 512 bits in 5 ms − 2 ms of guards.
        let nq = no_queue_bps(&sends(), &s).unwrap();
        assert!((nq - 512.0 / 0.003).abs() < 1e-6, "{nq}");
        // 6 × (512/R + 0.002) = 1 s.
        let st = stable_bps(&sends(), &s).unwrap();
        assert!((6.0 * s.airtime_s(st) - 1.0).abs() < 1e-12, "{st}");
        assert!(st < nq);
    }

    #[test]
    fn degenerate_sequences() {
        let s = ideal_shape();
        assert_eq!(no_queue_bps(&[], &s), Some(0.0));
        assert_eq!(no_queue_bps(&[7], &s), Some(0.0));
        assert_eq!(stable_bps(&[], &s), Some(0.0));
        assert_eq!(stable_bps(&[7], &s), Some(0.0));
        assert_eq!(no_queue_bps(&[3, 3], &s), None, "two offers at once");
        let guarded = MessageShape { guard_s: 0.01, ..s };
        assert_eq!(no_queue_bps(&sends(), &guarded), None, "guard ≥ 5 ms gap");
        assert_eq!(stable_bps(&[0, 5 * MS, 10 * MS], &guarded), None);
    }

    /// Replay the sequence through the channel model itself at `bps`: how many offers had
    /// to wait for the channel.
    fn waits_on_channel(cfg: &LinkConfig, times: &[u64], bps: f64) -> usize {
        let mut cfg = cfg.clone();
        cfg.bitrate_bps = Some(bps);
        cfg.queue = QueuePolicy::Fifo { capacity: None };
        let mut link = AcousticLink::new(&cfg, 1).unwrap();
        for (id, t) in times.iter().enumerate() {
            link.offer(
                SimTime::from_nanos(*t),
                id as u64,
                ActuatorCommand::ENCODED_LEN,
            )
            .unwrap();
        }
        let end = SimTime::from_nanos(times.last().unwrap() + 100 * 1000 * MS);
        link.finish(end)
            .unwrap()
            .filter(|o| o.tx_start != Some(o.offered_at))
            .count()
    }

    #[test]
    fn no_queue_rate_is_the_threshold_of_the_channel_model() {
        for name in ["ideal", "whoi-fsk80", "nanomodem", "whoi-psk5000"] {
            let mut cfg = preset(name).unwrap();
            cfg.guard_s = 0.0005;
            let s = MessageShape::of(&cfg, ActuatorCommand::ENCODED_LEN).unwrap();
            let r = no_queue_bps(&sends(), &s).unwrap();
            assert_eq!(waits_on_channel(&cfg, &sends(), r * 1.0001), 0, "{name}");
            assert!(waits_on_channel(&cfg, &sends(), r * 0.999) > 0, "{name}");
        }
    }

    /// FIFO backlog (unfinished work, s) at the start of each of `periods` repetitions of
    /// the offers at `times` with period `span`.
    fn periodic_backlog(times: &[u64], span: u64, airtime_s: f64, periods: u64) -> Vec<f64> {
        let times = &times[..times.len() - 1];
        let mut busy_until = 0.0_f64;
        let mut out = Vec::new();
        for p in 0..periods {
            let base = (p * span) as f64 / 1e9;
            out.push((busy_until - base).max(0.0));
            for t in times {
                let t = base + *t as f64 / 1e9;
                busy_until = busy_until.max(t) + airtime_s;
            }
        }
        out
    }

    #[test]
    fn stable_rate_is_the_threshold_of_backlog_growth() {
        let s = MessageShape {
            guard_s: 0.002,
            ..ideal_shape()
        };
        let span = sends().last().unwrap() - sends()[0];
        let r = stable_bps(&sends(), &s).unwrap();
        let above = periodic_backlog(&sends(), span, s.airtime_s(r * 1.001), 200);
        let below = periodic_backlog(&sends(), span, s.airtime_s(r * 0.99), 200);
        assert!(above[199] <= above[10] + 1e-9, "bounded above the rate");
        assert!(
            below[199] > below[100] + 0.1 && below[100] > below[10] + 0.1,
            "grows below it"
        );
    }
}
