//! The timing of a TDMA acoustic loop, and a cheap rule that says whether a prescribed funnel
//! can be held over it at all.
//!
//! **Timing** ([`LoopTiming`]). One half-duplex modem pair at range d shares the water by
//! TDMA: a cycle is one sensor slot (vehicle → controller) then one actuator slot
//! (controller → vehicle). A transmission starts at its slot's start and must end, with
//! the propagation d/c and a guard, inside the slot, so a slot lasts at least
//! airtime + d/c + guard (rounded up here to a slot quantum). Airtime counts whole frames:
//! ⌈bytes / frame⌉ · frame · 8 / bit rate (the WHOI PSK rate-5 frame is 256 B,
//! `../shared/channel-facts.md`). With `whoi-psk5000` at 1 km, 1-frame messages and a
//! 0.1 s guard both slots are 1.2 s: the vehicle samples at 2.4k s, the sample arrives at
//! 2.4k + 1.0763 s, the controller sends at 2.4k + 1.2 s and the packet's first command
//! applies at 2.4k + 2.2763 s (2.280 s on the 5 ms grid).
//!
//! **Feasibility** ([`check_funnel`]). No controller can hold a funnel that shrinks faster
//! than the vehicle can move before its commands arrive. Per axis i, with
//! δ_i = min(δ1,i, δ2,i):
//!
//! - **R1, start-up**: until the first command applies at t₁ the vehicle coasts, so its
//!   error can grow to e₁ = |s_i(0)| + |ṡ_i(0)| t₁ + ½ ā_i t₁² (ā_i bounds the relative
//!   acceleration while coasting: |η̈_d| plus the drag deceleration). Required:
//!   e₁ < δ_i μ_i(t₁).
//! - **R2, shrink rate**: after t₁ the error can close at most at the vehicle's spare speed
//!   V_s = V_max − |η̇_d|, so the funnel must stay above e₁ − V_s (t − t₁) for all t ≥ t₁.
//!   Since δμ is convex and decreasing this is checked on a grid to where the line reaches 0.
//! - **R3, steady state**: between two measurements the controller acts on a prediction
//!   whose error, for an unmodelled acceleration a_u and velocity v_u (after whatever
//!   compensation is used), grows to v_u T_p + ½ a_u T_p² over the prediction horizon
//!   T_p = (first-command offset) + (1 + n_lost) · cycle. Required: it stays below
//!   margin · δ_i μ_i,∞ (margin < 1 leaves room for the law's own tracking error).
//!
//! The rules are necessary, not sufficient: they ignore the turning dynamics, the actuator
//! limits beyond V_max and the law's gains. Without compensation (the paper's law fed the
//! last state received), T_p is the age of information and a_u is the whole of the
//! vehicle's motion the law does not see, so R3 fails on any acoustic link.

use crate::funnel::Funnel;
use nalgebra::Vector3;

/// The TDMA timing of the loop, parametric in range, bit rate and message sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopTiming {
    /// d, m.
    pub range_m: f64,
    /// c, m/s (1500).
    pub sound_speed_m_s: f64,
    /// Bit rate, bit/s.
    pub bitrate_bps: f64,
    /// Frame size, bytes; a message is padded to whole frames.
    pub frame_bytes: usize,
    /// Largest payload of one packet, bytes.
    pub max_payload_bytes: usize,
    /// Guard time per slot, s.
    pub guard_s: f64,
    /// Slots are rounded up to a multiple of this, s (a multiple of the sample time).
    pub slot_quantum_s: f64,
    /// Sensor message, bytes.
    pub sensor_bytes: usize,
    /// Actuator packet, bytes.
    pub packet_bytes: usize,
    /// Controller sample time T_s, s (command times are rounded up to it).
    pub sample_s: f64,
}

impl LoopTiming {
    /// The WHOI Micro-Modem PSK rate-5 pair (5000 bps, 256-byte frames, at most 8 frames
    /// = 2048 B per packet) at `range_m`, 0.1 s guard, 50 ms slot quantum, 5 ms sample,
    /// with the given message sizes.
    pub fn whoi_psk5000(range_m: f64, sensor_bytes: usize, packet_bytes: usize) -> Self {
        Self {
            range_m,
            sound_speed_m_s: 1500.0,
            bitrate_bps: 5000.0,
            frame_bytes: 256,
            max_payload_bytes: 2048,
            guard_s: 0.1,
            slot_quantum_s: 0.05,
            sensor_bytes,
            packet_bytes,
            sample_s: 0.005,
        }
    }

    /// d / c, s.
    pub fn propagation_s(&self) -> f64 {
        self.range_m / self.sound_speed_m_s
    }

    /// Airtime of a message of `bytes`, whole frames, s.
    pub fn airtime_s(&self, bytes: usize) -> f64 {
        let frames = bytes.div_ceil(self.frame_bytes.max(1)).max(1);
        (frames * self.frame_bytes * 8) as f64 / self.bitrate_bps
    }

    fn slot_for(&self, bytes: usize) -> f64 {
        let need = self.airtime_s(bytes) + self.propagation_s() + self.guard_s;
        (need / self.slot_quantum_s - 1e-9).ceil() * self.slot_quantum_s
    }

    /// The sensor slot, s.
    pub fn sensor_slot_s(&self) -> f64 {
        self.slot_for(self.sensor_bytes)
    }

    /// The actuator slot, s.
    pub fn actuator_slot_s(&self) -> f64 {
        self.slot_for(self.packet_bytes)
    }

    /// The TDMA cycle, s.
    pub fn cycle_s(&self) -> f64 {
        self.sensor_slot_s() + self.actuator_slot_s()
    }

    /// When a sensor sample taken at a cycle's start arrives, from that start, s.
    pub fn sensor_arrival_s(&self) -> f64 {
        self.airtime_s(self.sensor_bytes) + self.propagation_s()
    }

    /// When the actuator packet arrives, from the cycle's start, s.
    pub fn packet_arrival_s(&self) -> f64 {
        self.sensor_slot_s() + self.airtime_s(self.packet_bytes) + self.propagation_s()
    }

    /// When the packet's first command applies, from the cycle's start: its arrival rounded
    /// up to the sample grid, s.
    pub fn command_offset_s(&self) -> f64 {
        (self.packet_arrival_s() / self.sample_s - 1e-9).ceil() * self.sample_s
    }

    /// T_p: the age of the newest measurement when the last command planned from it is
    /// applied, with `lost` consecutive packets lost, s.
    pub fn prediction_horizon_s(&self, lost: u32) -> f64 {
        self.command_offset_s() + f64::from(1 + lost) * self.cycle_s()
    }

    /// One-way delay of the actuator link (airtime + propagation), s.
    pub fn actuator_delay_s(&self) -> f64 {
        self.airtime_s(self.packet_bytes) + self.propagation_s()
    }

    /// Problems with this timing (empty if it is usable).
    pub fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        if self.packet_bytes > self.max_payload_bytes {
            p.push(format!(
                "the actuator packet of {} B exceeds the modem's {} B payload",
                self.packet_bytes, self.max_payload_bytes
            ));
        }
        if self.sensor_bytes > self.max_payload_bytes {
            p.push(format!(
                "the sensor message of {} B exceeds the modem's {} B payload",
                self.sensor_bytes, self.max_payload_bytes
            ));
        }
        let q = self.slot_quantum_s / self.sample_s;
        if (q - q.round()).abs() > 1e-9 {
            p.push("the slot quantum must be a multiple of the sample time".into());
        }
        p
    }
}

/// What R1–R3 need besides the funnel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeasibilityInput {
    /// s(0), m.
    pub s0: Vector3<f64>,
    /// ṡ(0) = η̇(0) − η̇_d(0), m/s.
    pub s0_dot: Vector3<f64>,
    /// ā: bound on the relative acceleration while coasting, m/s².
    pub coast_accel: Vector3<f64>,
    /// V_s = V_max − |η̇_d|, m/s.
    pub spare_speed_m_s: f64,
    /// t₁, when the first command applies, s (0 if a first packet is pre-loaded).
    pub first_command_s: f64,
    /// v_u, unmodelled velocity after compensation, m/s.
    pub unmodelled_velocity_m_s: f64,
    /// a_u, unmodelled acceleration after compensation, m/s².
    pub unmodelled_accel_m_s2: f64,
    /// T_p, s ([`LoopTiming::prediction_horizon_s`]).
    pub prediction_horizon_s: f64,
    /// The share of δ μ∞ the prediction error may take (e.g. 0.5).
    pub margin: f64,
}

/// The outcome per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Feasibility {
    /// R1: δ μ(t₁) − e₁ per axis, m (must be > 0).
    pub start_margin_m: Vector3<f64>,
    /// R2: min over t ≥ t₁ of δ μ(t) − (e₁ − V_s (t − t₁)) per axis, m (must be > 0).
    pub shrink_margin_m: Vector3<f64>,
    /// R3: margin · δ μ∞ − (v_u T_p + ½ a_u T_p²) per axis, m (must be > 0).
    pub steady_margin_m: Vector3<f64>,
    /// One sentence per failed rule and axis.
    pub warnings: Vec<String>,
}

impl Feasibility {
    /// True if every rule holds on every axis.
    pub fn ok(&self) -> bool {
        self.warnings.is_empty()
    }
}

/// Check R1–R3 (module docs) for `funnel`.
pub fn check_funnel(funnel: &Funnel, input: &FeasibilityInput) -> Feasibility {
    let t1 = input.first_command_s.max(0.0);
    let delta = Vector3::from_fn(|i, _| funnel.delta_1[i].min(funnel.delta_2[i]));
    let bound = |t: f64| delta.component_mul(&funnel.mu(t));
    let e1 = Vector3::from_fn(|i, _| {
        input.s0[i].abs() + input.s0_dot[i].abs() * t1 + 0.5 * input.coast_accel[i] * t1 * t1
    });
    let start_margin_m = bound(t1) - e1;
    let mut shrink_margin_m = start_margin_m;
    let vs = input.spare_speed_m_s.max(1e-9);
    for i in 0..3 {
        let t_zero = e1[i].max(0.0) / vs;
        let n = 400;
        for k in 0..=n {
            let dt = t_zero * k as f64 / n as f64;
            let m = bound(t1 + dt)[i] - (e1[i] - vs * dt);
            shrink_margin_m[i] = shrink_margin_m[i].min(m);
        }
    }
    let tp = input.prediction_horizon_s;
    let drift = input.unmodelled_velocity_m_s * tp + 0.5 * input.unmodelled_accel_m_s2 * tp * tp;
    let steady_margin_m =
        delta.component_mul(&funnel.mu_inf) * input.margin - Vector3::repeat(drift);
    let mut warnings = Vec::new();
    for i in 0..3 {
        if start_margin_m[i] <= 0.0 {
            warnings.push(format!(
                "R1 s{}: coasting {t1:.2} s to the first command the error can reach {:.2} m, the funnel is ±{:.2} m then",
                i + 1,
                e1[i],
                bound(t1)[i]
            ));
        } else if shrink_margin_m[i] <= 0.0 {
            warnings.push(format!(
                "R2 s{}: the funnel shrinks faster than the vehicle's spare speed {vs:.2} m/s can close a {:.2} m error",
                i + 1,
                e1[i]
            ));
        }
        if steady_margin_m[i] <= 0.0 {
            warnings.push(format!(
                "R3 s{}: a prediction over {tp:.2} s drifts {drift:.2} m, more than {:.0} % of the final bound ±{:.2} m",
                i + 1,
                input.margin * 100.0,
                delta[i] * funnel.mu_inf[i]
            ));
        }
    }
    Feasibility {
        start_margin_m,
        shrink_margin_m,
        steady_margin_m,
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PerformanceConfig;

    #[test]
    fn the_brief_timing_at_one_kilometre() {
        let t = LoopTiming::whoi_psk5000(1000.0, 133, 253);
        assert!((t.airtime_s(253) - 0.4096).abs() < 1e-12);
        assert!((t.propagation_s() - 0.666_666_666_7).abs() < 1e-9);
        assert!((t.sensor_slot_s() - 1.2).abs() < 1e-9);
        assert!((t.actuator_slot_s() - 1.2).abs() < 1e-9);
        assert!((t.cycle_s() - 2.4).abs() < 1e-9);
        assert!((t.sensor_arrival_s() - 1.076_266_666_7).abs() < 1e-9);
        assert!((t.packet_arrival_s() - 2.276_266_666_7).abs() < 1e-9);
        assert!((t.command_offset_s() - 2.28).abs() < 1e-9);
        assert!((t.prediction_horizon_s(0) - 4.68).abs() < 1e-9);
        assert!(t.problems().is_empty());
        // Two frames (H = 40) need a longer actuator slot.
        let t2 = LoopTiming::whoi_psk5000(1000.0, 133, 25 + 12 * 40);
        assert!((t2.actuator_slot_s() - 1.6).abs() < 1e-9);
        assert!(LoopTiming::whoi_psk5000(1000.0, 133, 4000).problems().len() == 1);
    }

    #[test]
    fn the_paper_funnel_fails_at_one_kilometre_and_a_slow_one_passes() {
        let t = LoopTiming::whoi_psk5000(1000.0, 133, 253);
        let paper = Funnel::new(&PerformanceConfig::paper());
        let input = FeasibilityInput {
            s0: Vector3::new(15.0, 5.0, 5.0),
            s0_dot: Vector3::new(0.0, 4.5, 2.0),
            coast_accel: Vector3::new(0.7, 0.7, 0.1),
            spare_speed_m_s: 0.5,
            first_command_s: t.command_offset_s(),
            unmodelled_velocity_m_s: 0.0,
            unmodelled_accel_m_s2: 0.0,
            prediction_horizon_s: t.prediction_horizon_s(0),
            margin: 0.5,
        };
        let f = check_funnel(&paper, &input);
        assert!(!f.ok());
        assert!(
            f.warnings.iter().any(|w| w.starts_with("R1 s2")),
            "{:?}",
            f.warnings
        );
        let slow = Funnel::new(&PerformanceConfig {
            delta_1: [0.75, 0.7, 0.7],
            delta_2: [1.0, 0.7, 0.7],
            g: [0.15, 0.15, 0.15],
            mu_0: [6.0, 3.0, 3.0],
            mu_inf: [2.0, 1.0, 1.0],
        });
        let near = FeasibilityInput {
            s0: Vector3::new(1.0, 0.5, 0.3),
            s0_dot: Vector3::zeros(),
            coast_accel: Vector3::new(0.1, 0.05, 0.01),
            unmodelled_accel_m_s2: 0.01,
            ..input
        };
        let f = check_funnel(&slow, &near);
        assert!(f.ok(), "{:?}", f.warnings);
        // An unmodelled 0.2 m/s current over a 4.68 s prediction is 0.94 m: too much.
        let current = FeasibilityInput {
            unmodelled_velocity_m_s: 0.2,
            ..near
        };
        let f = check_funnel(&slow, &current);
        assert!(
            f.warnings.iter().any(|w| w.starts_with("R3 s2")),
            "{:?}",
            f.warnings
        );
    }
}
