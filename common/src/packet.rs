//! Messages of packetised predictive control over an acoustic modem: the command packet
//! (controller → vehicle) that carries H timed commands, and the sensor report (vehicle →
//! controller) that carries its sample time and what the vehicle has applied.
//!
//! These are plain data with their modelled payload sizes, for the design study and the
//! pure cores (`murmur_plant::playback`, `murmur_controller::ppc`). They are not yet part of
//! the wire codec (`crate::wire`); when they are, their encoded lengths must equal
//! [`CommandPacket::payload_bytes`] and [`SensorReport::PAYLOAD_BYTES`].
//!
//! **Command packet** (uniformly spaced commands, so no per-command time is sent):
//! header 25 B = version 1 + sequence 4 (u32) + send time 8 (ns) + first application time
//! t₀ 8 (ns) + spacing Δ 2 (ms, u16) + count 1 + flags 1, then H × 12 B
//! (τX, τM, τN as f32). Command j applies from t₀ + jΔ until the next one; the last is held
//! until the packet's end t₀ + HΔ and beyond, until a newer packet takes over. One 256-byte
//! WHOI PSK frame carries ⌊(256 − 25)/12⌋ = 19 commands ([`CommandPacket::max_commands`]).
//!
//! **Sensor report**: the 113-byte sample of `crate::wire::SensorSample` (sequence, sample
//! time, η, ζ, ϖ) plus the sequence number of the command packet the vehicle was playing at
//! the sample time (4 B, u32), a receipt mask of the last 32 packets (4 B) and the actuator
//! positions δs, δr, n (3 × f32): 133 B, one 256-byte frame.

use crate::state::{Actuation, VehicleState};
use crate::time::SimTime;

/// What a packet's commands were planned on, for the vehicle's plan tracker
/// (`[controller.compensation.tracking]`, `murmur_plant::tracking`): the report the
/// controller's prediction started from and its estimate θ̂ = (v̂_c, d̂) then. With these
/// and the commands it played since that report, the vehicle rebuilds the trajectory the
/// controller predicted and planned the commands on.
///
/// Modelled bytes ([`PlanAnchor::BYTES`]): the report's sequence number modulo 2¹⁶ (2 B;
/// reports 5.5 min apart cannot be confused) and v̂_c, d̂ as 9 × f32, 38 B in all; flagged
/// in the header's flags byte.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanAnchor {
    /// The sequence number (sample index) of the report the prediction started from.
    pub report_seq: u64,
    /// v̂_c, the current the prediction assumed, NED, m/s.
    pub current_ned: [f64; 3],
    /// d̂, the body force [X, Y, Z, K, M, N] the prediction assumed, N and N m.
    pub force: [f64; 6],
}

impl PlanAnchor {
    /// Modelled bytes of an anchor: 2 + 9 × 4.
    pub const BYTES: usize = 2 + 9 * 4;
}

/// H timed commands, uniformly spaced.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandPacket {
    /// Sequence number, +1 per packet sent.
    pub seq: u64,
    /// When the controller sent it.
    pub t_sent: SimTime,
    /// t₀, when the first command applies.
    pub t_first: SimTime,
    /// Δ, the spacing of the commands (> 0).
    pub spacing: SimTime,
    /// τ_j, j = 0..H−1.
    pub taus: Vec<Actuation>,
    /// What the commands were planned on (`None` without the vehicle's plan tracker).
    pub anchor: Option<PlanAnchor>,
}

impl CommandPacket {
    /// Modelled header bytes (see the module docs).
    pub const HEADER_BYTES: usize = 25;
    /// Modelled bytes per command: τX, τM, τN as f32.
    pub const COMMAND_BYTES: usize = 12;

    /// H.
    pub fn len(&self) -> usize {
        self.taus.len()
    }

    /// True if the packet carries no command.
    pub fn is_empty(&self) -> bool {
        self.taus.is_empty()
    }

    /// The modelled payload, 25 + 12 H bytes, and [`PlanAnchor::BYTES`] with an anchor.
    pub fn payload_bytes(&self) -> usize {
        Self::bytes_for(self.len()) + self.anchor.map_or(0, |_| PlanAnchor::BYTES)
    }

    /// 25 + 12 H bytes.
    pub fn bytes_for(commands: usize) -> usize {
        Self::HEADER_BYTES + Self::COMMAND_BYTES * commands
    }

    /// The most commands a payload of `payload_bytes` can carry (19 in one 256-byte frame,
    /// 168 in the WHOI maximum of 2048 B).
    pub fn max_commands(payload_bytes: usize) -> usize {
        payload_bytes.saturating_sub(Self::HEADER_BYTES) / Self::COMMAND_BYTES
    }

    /// When command `j` applies: t₀ + jΔ.
    pub fn t_command(&self, j: usize) -> SimTime {
        SimTime::from_nanos(
            self.t_first
                .as_nanos()
                .saturating_add(self.spacing.as_nanos().saturating_mul(j as u64)),
        )
    }

    /// The planned end of the sequence, t₀ + HΔ.
    pub fn t_end(&self) -> SimTime {
        self.t_command(self.len())
    }

    /// The command of the sequence in force at `t` (the last with t_j ≤ t; the last one
    /// beyond the end), or `None` before t₀ or if empty.
    pub fn command_at(&self, t: SimTime) -> Option<(usize, Actuation)> {
        if t < self.t_first || self.taus.is_empty() || self.spacing == SimTime::ZERO {
            return None;
        }
        let j = ((t - self.t_first).as_nanos() / self.spacing.as_nanos()) as usize;
        let j = j.min(self.taus.len() - 1);
        Some((j, self.taus[j]))
    }
}

/// What the vehicle's plan tracker added to the packets' commands between two reports
/// (`[controller.compensation.tracking]`), so that the controller's residual observer
/// predicts the vehicle with the commands it really applied: the mean correction
/// [τX, τM, τN] over each of [`Corrections::WINDOWS`] equal windows of the samples since
/// the report `since` (the last window may be shorter).
///
/// Modelled bytes ([`Corrections::BYTES`]): `since` modulo 2¹⁶ (2 B) and 8 × 3 means as
/// i16 scaled to `max_correction` (48 B); the values carried are the quantised ones
/// ([`Corrections::quantise`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corrections {
    /// The sequence number of the vehicle's previous report.
    pub since: u64,
    /// The mean correction per window, oldest first.
    pub means: [[f64; 3]; Corrections::WINDOWS],
}

impl Corrections {
    /// Windows per report.
    pub const WINDOWS: usize = 8;
    /// Modelled bytes: 2 + 8 × 3 × 2.
    pub const BYTES: usize = 2 + Self::WINDOWS * 3 * 2;

    /// Samples per window for `n` samples between the reports: ⌈n / 8⌉ (at least 1).
    pub fn window(n: usize) -> usize {
        n.div_ceil(Self::WINDOWS).max(1)
    }

    /// The correction over sample `k` of the `n` samples between the reports.
    pub fn at(&self, k: usize, n: usize) -> [f64; 3] {
        self.means[(k / Self::window(n)).min(Self::WINDOWS - 1)]
    }

    /// Add the correction of each sample to `taus`, the commands of the samples between
    /// the two reports.
    pub fn add_to(&self, taus: &mut [Actuation]) {
        let n = taus.len();
        for (k, tau) in taus.iter_mut().enumerate() {
            let [x, m, nn] = self.at(k, n);
            tau.tau_x_n += x;
            tau.tau_m_nm += m;
            tau.tau_n_nm += nn;
        }
    }

    /// `value` as an i16 scaled to ±`max` carries it: round(value / max · 32767) · max /
    /// 32767, clamped to ±max (0 for max = 0).
    pub fn quantise(value: f64, max: f64) -> f64 {
        if !(max > 0.0 && value.is_finite()) {
            return 0.0;
        }
        let q = (value / max * 32767.0).round().clamp(-32767.0, 32767.0);
        q * max / 32767.0
    }
}

/// A sensor sample with what the vehicle has applied (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReport {
    /// Sample sequence number.
    pub seq: u64,
    /// When the state was measured.
    pub t_sample: SimTime,
    /// The measured state.
    pub state: VehicleState,
    /// The command packet the vehicle was playing at `t_sample` (`None`: its default).
    pub applied_packet: Option<u64>,
    /// Bit i set if packet (newest received − i) has been received by `t_sample`.
    pub received_mask: u32,
    /// The newest packet received by `t_sample`.
    pub newest_received: Option<u64>,
    /// Actuator positions [δs (rad), δr (rad), n (rad/s)] held at `t_sample`.
    pub positions: [f64; 3],
    /// The vehicle's onboard estimate d̂ = [X, Y, Z, K, M, N] of the body force its nominal
    /// model misses, N and N m, at `t_sample` (`[sensor.estimator]`; all 0 without one).
    pub force_estimate: [f64; 6],
    /// The vehicle's measurement of the current v̂_c, NED, m/s, at `t_sample`
    /// (`[sensor.estimator.water_track]`; all 0 without one).
    pub current_estimate: [f64; 3],
    /// The command [τX, τM, τN] the vehicle plays when no packet plays: its trim command
    /// after `[initial.trim]`, else the scenario's default command.
    pub default_command: [f64; 3],
    /// What the plan tracker added since the previous report (`None` without one).
    pub corrections: Option<Corrections>,
}

impl SensorReport {
    /// What a report adds to a sensor sample: packet playing (4), receipt mask (4), actuator
    /// positions (3 × 4) = 20 bytes.
    pub const EXTRA_BYTES: usize = 4 + 4 + 12;
    /// Modelled payload with an f64 sample: 113 + 20 = 133 bytes.
    pub const PAYLOAD_BYTES: usize = 113 + Self::EXTRA_BYTES;

    /// True if packet `seq` had been received by the sample time (as far as the 32-packet
    /// mask reaches; older packets count as received).
    pub fn received(&self, seq: u64) -> bool {
        match self.newest_received {
            None => false,
            Some(newest) if seq > newest => false,
            Some(newest) => {
                let back = newest - seq;
                back >= 32 || self.received_mask & (1u32 << back) != 0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet(h: usize) -> CommandPacket {
        CommandPacket {
            seq: 3,
            t_sent: SimTime::from_millis(1200),
            t_first: SimTime::from_millis(2280),
            spacing: SimTime::from_millis(150),
            taus: (0..h)
                .map(|j| Actuation {
                    tau_x_n: j as f64,
                    ..Actuation::default()
                })
                .collect(),
            anchor: None,
        }
    }

    #[test]
    fn one_whoi_frame_carries_nineteen_commands() {
        assert_eq!(CommandPacket::max_commands(256), 19);
        assert_eq!(CommandPacket::bytes_for(19), 253);
        assert_eq!(CommandPacket::max_commands(2048), 168);
        assert_eq!(packet(19).payload_bytes(), 253);
        assert_eq!(SensorReport::PAYLOAD_BYTES, 133);
    }

    #[test]
    fn command_at_follows_the_schedule_and_holds_the_last() {
        let p = packet(4);
        assert_eq!(p.command_at(SimTime::from_millis(2279)), None);
        assert_eq!(
            p.command_at(SimTime::from_millis(2280)).map(|c| c.0),
            Some(0)
        );
        assert_eq!(
            p.command_at(SimTime::from_millis(2429)).map(|c| c.0),
            Some(0)
        );
        assert_eq!(
            p.command_at(SimTime::from_millis(2430)).map(|c| c.0),
            Some(1)
        );
        assert_eq!(p.t_end(), SimTime::from_millis(2880));
        assert_eq!(
            p.command_at(SimTime::from_millis(9000)).map(|c| c.0),
            Some(3)
        );
    }

    #[test]
    fn receipt_mask_reads_back() {
        let r = SensorReport {
            seq: 0,
            t_sample: SimTime::ZERO,
            state: VehicleState::rest(),
            applied_packet: Some(5),
            received_mask: 0b1011,
            newest_received: Some(7),
            force_estimate: [0.0; 6],
            current_estimate: [0.0; 3],
            default_command: [0.0; 3],
            corrections: None,
            positions: [0.0; 3],
        };
        assert!(r.received(7) && r.received(6) && !r.received(5) && r.received(4));
        assert!(!r.received(8));
        assert!(!r.received(0));
    }
}
