//! The vehicle's playback buffer: it applies timed commands at their application times.
//!
//! A [`CommandPacket`] carries H commands τ_j with application times t₀ + jΔ (packetised
//! predictive control, Quevedo & Nešić 2011; the controller plans them for a constant,
//! known delay). At every sample t, in this order ([`Playback::at`]):
//! 1. every packet that has **arrived** by t (arrival ≤ t) is taken in arrival order; a
//!    packet older than the newest one taken is stale and dropped;
//! 2. the newest arrived packet with t ≥ t₀ is the **playing sequence**; a packet that
//!    arrives before its t₀ waits, and the previous sequence keeps playing until then;
//! 3. the command applied is the playing sequence's last τ_j with t₀ + jΔ ≤ t. Commands
//!    whose time had passed when their packet arrived are **late**: the newest of them is
//!    applied on arrival, and every one of them is counted ([`PlaybackStats::late_commands`]);
//! 4. when a packet is lost or late the vehicle **continues along the last sequence**;
//!    past its end (t ≥ t₀ + HΔ) it holds the last command, and such samples are counted
//!    ([`PlaybackStats::samples_beyond_sequence`]). Before any packet the vehicle applies
//!    its default command.
//!
//! It also keeps what the sensor report tells the controller: the packet playing at the
//! sample time and the receipt mask of the last 32 packets.
//!
//! ```
//! use murmur_common::packet::CommandPacket;
//! use murmur_common::{Actuation, SimTime};
//! use murmur_plant::playback::Playback;
//!
//! let ms = SimTime::from_millis;
//! let tau = |x| Actuation { tau_x_n: x, ..Actuation::default() };
//! let mut pb = Playback::new(tau(2.33));
//! // Sent at 1.2 s, arrives at 2.2763 s, first of 19 commands due at 2.28 s, every 0.32 s.
//! let packet = CommandPacket { seq: 0, t_sent: ms(1200), t_first: ms(2280), spacing: ms(320), taus: (0..19).map(|j| tau(j as f64)).collect(), anchor: None };
//! pb.deliver(SimTime::from_nanos(2_276_266_667), packet);
//! assert_eq!(pb.at(ms(2275)).tau, tau(2.33)); // the default until the first command is due
//! assert_eq!(pb.at(ms(2280)).command, Some(0));
//! assert_eq!(pb.at(ms(2600)).command, Some(1));
//! ```

use murmur_common::packet::CommandPacket;
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;

/// What the buffer counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlaybackStats {
    /// Packets that arrived.
    pub packets_arrived: u64,
    /// Packets that arrived after a newer one and were dropped.
    pub packets_stale: u64,
    /// Commands whose application time had passed when their packet arrived.
    pub late_commands: u64,
    /// Samples that applied the last command of a sequence past its planned end.
    pub samples_beyond_sequence: u64,
    /// Samples that applied the default command (no packet playing yet).
    pub samples_default: u64,
}

/// The command applied at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// τ to apply.
    pub tau: Actuation,
    /// The playing packet's sequence number (`None`: the default command).
    pub packet: Option<u64>,
    /// The command's index j in its packet.
    pub command: Option<usize>,
    /// True if the sample is past the playing sequence's planned end.
    pub beyond_sequence: bool,
}

/// The playback buffer.
#[derive(Debug, Clone)]
pub struct Playback {
    default: Actuation,
    /// Delivered packets with their arrival times, not yet arrived at the last `at`.
    in_flight: Vec<(SimTime, CommandPacket)>,
    /// The sequence being played.
    playing: Option<CommandPacket>,
    /// Arrived packets newer than the playing one, waiting for their t₀, oldest first.
    waiting: Vec<CommandPacket>,
    newest: Option<u64>,
    mask: u32,
    stats: PlaybackStats,
}

impl Playback {
    /// An empty buffer that applies `default` until a first sequence plays.
    pub fn new(default: Actuation) -> Self {
        Self {
            default,
            in_flight: Vec::new(),
            playing: None,
            waiting: Vec::new(),
            newest: None,
            mask: 0,
            stats: PlaybackStats::default(),
        }
    }

    /// A packet the link will deliver at `arrive` (it may be handed over early; it only
    /// counts from `arrive` on).
    pub fn deliver(&mut self, arrive: SimTime, packet: CommandPacket) {
        self.in_flight.push((arrive, packet));
    }

    /// The command at sample time `t` (steps 1–4 of the module docs). Times must not
    /// decrease between calls.
    pub fn at(&mut self, t: SimTime) -> Applied {
        self.take_arrivals(t);
        // The newest waiting packet whose first command is due plays; older ones are done.
        if let Some(k) = self.waiting.iter().rposition(|w| t >= w.t_first) {
            let rest = self.waiting.split_off(k + 1);
            self.playing = self.waiting.pop();
            self.waiting = rest;
        }
        let Some(p) = &self.playing else {
            self.stats.samples_default += 1;
            return Applied {
                tau: self.default,
                packet: None,
                command: None,
                beyond_sequence: false,
            };
        };
        let beyond = t >= p.t_end();
        if beyond {
            self.stats.samples_beyond_sequence += 1;
        }
        match p.command_at(t) {
            Some((j, tau)) => Applied {
                tau,
                packet: Some(p.seq),
                command: Some(j),
                beyond_sequence: beyond,
            },
            None => Applied {
                tau: self.default,
                packet: Some(p.seq),
                command: None,
                beyond_sequence: beyond,
            },
        }
    }

    fn take_arrivals(&mut self, t: SimTime) {
        let mut arrived: Vec<(SimTime, CommandPacket)> = Vec::new();
        let mut k = 0;
        while k < self.in_flight.len() {
            if self.in_flight[k].0 <= t {
                arrived.push(self.in_flight.swap_remove(k));
            } else {
                k += 1;
            }
        }
        arrived.sort_by_key(|(a, p)| (*a, p.seq));
        for (arrive, p) in arrived {
            self.stats.packets_arrived += 1;
            let stale = self.newest.is_some_and(|n| p.seq < n);
            self.mark_received(p.seq);
            if stale {
                self.stats.packets_stale += 1;
                continue;
            }
            self.stats.late_commands +=
                (0..p.len()).filter(|&j| p.t_command(j) < arrive).count() as u64;
            self.waiting.retain(|w| w.seq < p.seq);
            self.waiting.push(p);
        }
    }

    fn mark_received(&mut self, seq: u64) {
        match self.newest {
            None => self.mask = 1,
            Some(n) if seq > n => {
                let shift = seq - n;
                self.mask = if shift >= 32 {
                    1
                } else {
                    (self.mask << shift) | 1
                };
            }
            Some(n) => {
                let back = n - seq;
                if back < 32 {
                    self.mask |= 1 << back;
                }
            }
        }
        self.newest = Some(self.newest.map_or(seq, |n| n.max(seq)));
    }

    /// The newest packet that has arrived so far.
    pub fn newest_received(&self) -> Option<u64> {
        self.newest
    }

    /// Bit i set if packet ([`Playback::newest_received`] − i) has arrived.
    pub fn received_mask(&self) -> u32 {
        self.mask
    }

    /// The packet playing at the last [`Playback::at`].
    pub fn playing(&self) -> Option<u64> {
        self.playing.as_ref().map(|p| p.seq)
    }

    /// The anchor of the packet playing at the last [`Playback::at`], if it has one.
    pub fn playing_anchor(&self) -> Option<&murmur_common::packet::PlanAnchor> {
        self.playing.as_ref().and_then(|p| p.anchor.as_ref())
    }

    /// The counts so far.
    pub fn stats(&self) -> &PlaybackStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(x: u64) -> SimTime {
        SimTime::from_millis(x)
    }

    /// Packet `seq` with `h` commands from `t_first` every 100 ms, τX = 100 seq + j.
    fn packet(seq: u64, t_first: SimTime, h: usize) -> CommandPacket {
        CommandPacket {
            seq,
            t_sent: SimTime::ZERO,
            t_first,
            spacing: ms(100),
            taus: (0..h)
                .map(|j| Actuation {
                    tau_x_n: (100 * seq + j as u64) as f64,
                    ..Actuation::default()
                })
                .collect(),
            anchor: None,
        }
    }

    #[test]
    fn applies_each_command_at_its_time() {
        let mut pb = Playback::new(Actuation::default());
        pb.deliver(ms(900), packet(1, ms(1000), 5));
        assert_eq!(pb.at(ms(995)).packet, None);
        for k in 0..100 {
            let t = ms(1000 + 5 * k);
            let a = pb.at(t);
            let j = (5 * k / 100) as usize;
            assert_eq!(a.command, Some(j));
            assert_eq!(a.tau.tau_x_n, (100 + j) as f64);
            assert!(!a.beyond_sequence);
        }
        assert_eq!(pb.stats().late_commands, 0);
        assert_eq!(pb.stats().samples_default, 1);
    }

    #[test]
    fn an_early_packet_waits_for_its_first_command() {
        let mut pb = Playback::new(Actuation::default());
        pb.deliver(ms(0), packet(1, ms(0), 30));
        pb.deliver(ms(1000), packet(2, ms(2000), 10));
        assert_eq!(pb.at(ms(1500)).packet, Some(1));
        assert_eq!(pb.at(ms(1500)).command, Some(15));
        assert_eq!(pb.at(ms(2000)).packet, Some(2));
    }

    #[test]
    fn continues_through_a_lost_packet() {
        let mut pb = Playback::new(Actuation::default());
        // Packet 1 covers 1.0–3.0 s; packet 2 (due at 2.0 s) is lost; packet 3 at 3.0 s.
        pb.deliver(ms(1000), packet(1, ms(1000), 20));
        pb.deliver(ms(3000), packet(3, ms(3000), 20));
        let a = pb.at(ms(2500));
        assert_eq!((a.packet, a.command), (Some(1), Some(15)));
        assert_eq!(a.tau.tau_x_n, 115.0);
        assert_eq!(pb.at(ms(3000)).packet, Some(3));
        // Past the end of a sequence the last command is held and counted.
        let mut pb = Playback::new(Actuation::default());
        pb.deliver(ms(1000), packet(1, ms(1000), 5));
        let a = pb.at(ms(1600));
        assert_eq!((a.command, a.beyond_sequence), (Some(4), true));
        assert_eq!(pb.stats().samples_beyond_sequence, 1);
    }

    #[test]
    fn late_command_is_applied_on_arrival_and_counted() {
        let mut pb = Playback::new(Actuation::default());
        // Planned for 1.0 s but arrives at 1.25 s: commands 0, 1 and 2 (1.0, 1.1, 1.2 s)
        // are late; command 2 applies on arrival, then 3 at its time.
        pb.deliver(ms(1250), packet(1, ms(1000), 5));
        assert_eq!(pb.at(ms(1245)).packet, None);
        let a = pb.at(ms(1250));
        assert_eq!((a.packet, a.command), (Some(1), Some(2)));
        assert_eq!(pb.stats().late_commands, 3);
        assert_eq!(pb.at(ms(1300)).command, Some(3));
    }

    #[test]
    fn a_stale_packet_is_dropped_and_the_mask_records_receipts() {
        let mut pb = Playback::new(Actuation::default());
        pb.deliver(ms(100), packet(0, ms(100), 5));
        pb.deliver(ms(200), packet(2, ms(200), 5));
        pb.deliver(ms(300), packet(1, ms(300), 5));
        pb.at(ms(100));
        pb.at(ms(200));
        let a = pb.at(ms(300));
        assert_eq!(a.packet, Some(2));
        assert_eq!(pb.stats().packets_stale, 1);
        assert_eq!(pb.newest_received(), Some(2));
        assert_eq!(pb.received_mask(), 0b111);
        // Packet 3 lost, packet 4 received: bits for 4, 2, 1, 0.
        pb.deliver(ms(400), packet(4, ms(400), 5));
        pb.at(ms(400));
        assert_eq!(pb.received_mask(), 0b11101);
    }
}
