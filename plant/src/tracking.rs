//! The vehicle's plan tracker (`[controller.compensation.tracking]`): a local feedback that
//! holds the vehicle on the trajectory the controller predicted when it planned the packet
//! playing, so that what the controller's model gets wrong no longer accumulates over the
//! packet's open-loop horizon (an ancillary feedback around a nominal plan, as in tube MPC,
//! Mayne et al. 2005; the packets stay the paper's law planned on the prediction).
//!
//! **What the vehicle knows.** Every packet carries its
//! [`PlanAnchor`]: the report its prediction started from and θ̂ = (v̂_c, d̂) then. The
//! vehicle keeps the reports it sent (as the controller decodes them) and the commands its
//! playback buffer gave at every sample since. It holds the nominal model of
//! `[controller.model]` (never the plant's parameters, never the true current).
//!
//! **The reference** x̂. When a packet with an anchor starts to play at t₀, the vehicle
//! rebuilds the controller's prediction: from the anchored report x_m(t_m) over the
//! commands τ_k it played on [t_m, t₀) with the nominal model under θ̂, by the same step as
//! the controller's predictor ([`ModelStep`]); then one sample per sample with the command
//! playing. With the model exact and nothing lost, x̂ is the vehicle's own state to the
//! last bit, and the tracker adds nothing.
//!
//! **The feedback** ([`Tracker::command`]), with e_p = R1(ζ)ᵀ(p̂ − p) the position error in
//! body axes and the errors of θ, ψ (wrapped), u, q, r:
//!
//! τX = τX,k + k_x e_p,x + k_u (û − u)
//! τM = τM,k − k_z e_p,z + k_θ (θ̂ − θ) + k_q (q̂ − q)
//! τN = τN,k + k_y e_p,y + k_ψ (ψ̂ − ψ) + k_r (r̂ − r)
//!
//! each correction limited to ±`max_correction` (the actuator model limits the sum). A
//! vehicle below its plan pitches up, one to port of it yaws to starboard.
//!
//! Before the first packet with an anchor plays, and when its report is no longer kept,
//! the vehicle plays the packet's commands as they are (counted in
//! [`TrackingStats::unanchored_packets`]).

use crate::actuators::{ActuatorModel, ActuatorState};
use crate::dynamics::Dynamics;
use crate::error::PlantError;
use crate::integrator::steps_per_sample;
use crate::vehicle::ModelStep;
use murmur_common::controller_model::TrackingConfig;
use murmur_common::math::{r1, wrap_pi};
use murmur_common::packet::{Corrections, PlanAnchor};
use murmur_common::params::VehicleParams;
use murmur_common::state::{Actuation, VehicleState};
use murmur_common::time::SimTime;
use nalgebra::{Vector3, Vector6};
use std::collections::VecDeque;

/// Reports kept for anchors (16 TDMA cycles of `acoustic-1km`, 38 s).
const REPORTS_KEPT: usize = 16;

/// What the tracker did over the run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingStats {
    /// Samples with a reference.
    pub samples_tracked: u64,
    /// Packets whose reference was rebuilt from their anchor.
    pub anchored_packets: u64,
    /// Packets played without a reference (no anchor, or its report no longer kept).
    pub unanchored_packets: u64,
    /// Σ |correction| per axis [τX, τM, τN] over the samples tracked (N s / T_s, N m s / T_s).
    pub correction_sum: [f64; 3],
    /// Samples on which a correction reached its limit, per axis.
    pub correction_limited: [u64; 3],
}

/// A state of the reference: when, the vehicle, its actuators.
#[derive(Debug, Clone, Copy)]
struct Point {
    t: SimTime,
    x: VehicleState,
    positions: ActuatorState,
}

/// The trajectory being tracked: its packet, its θ̂, and where it is.
#[derive(Debug, Clone, Copy)]
struct Reference {
    at: Point,
    current_ned: Vector3<f64>,
    force: Vector6<f64>,
}

/// The plan tracker (module docs).
#[derive(Debug, Clone)]
pub struct Tracker {
    dynamics: Dynamics,
    actuators: ActuatorModel,
    sample: SimTime,
    rk4: (f64, u64),
    gains: TrackingConfig,
    /// The reports sent, as the controller decodes them: (sequence number, the report).
    reports: VecDeque<(u64, Point)>,
    /// The commands played at consecutive samples from `played_from`.
    played: VecDeque<Actuation>,
    played_from: SimTime,
    /// The packet whose reference this is (or was refused), and the reference.
    packet: Option<u64>,
    reference: Option<Reference>,
    /// The correction added at each sample since the last report.
    since_report: Vec<[f64; 3]>,
    /// The integral part of the correction.
    integral: [f64; 3],
    stats: TrackingStats,
}

impl Tracker {
    /// A tracker on the nominal `params` and `actuators`, for samples `sample` integrated
    /// at `step` (the plant's).
    ///
    /// # Errors
    /// [`PlantError`] for bad parameters or a sample that is not a multiple of the step.
    pub fn new(
        params: &VehicleParams,
        actuators: ActuatorModel,
        sample: SimTime,
        step: SimTime,
        gains: TrackingConfig,
    ) -> Result<Self, PlantError> {
        let Some(n) = steps_per_sample(sample, step) else {
            return Err(PlantError::Tracker {
                message: format!(
                    "the sample time {sample} must be a positive multiple of the step {step}"
                ),
            });
        };
        Ok(Self {
            dynamics: Dynamics::new(params)?,
            actuators,
            sample,
            rk4: (step.as_secs_f64(), n),
            gains,
            reports: VecDeque::new(),
            played: VecDeque::new(),
            played_from: SimTime::ZERO,
            packet: None,
            reference: None,
            since_report: Vec::new(),
            integral: [0.0; 3],
            stats: TrackingStats::default(),
        })
    }

    /// A report sent: sequence number `seq`, sample time `t`, the state and actuator
    /// positions [δs, δr, n] it carries (as the controller decodes them). Returns the
    /// corrections it carries: the window means of what the tracker added since the
    /// previous report, quantised as the report carries them (`None` for the first).
    pub fn on_report(
        &mut self,
        seq: u64,
        t: SimTime,
        x: &VehicleState,
        positions: [f64; 3],
    ) -> Option<Corrections> {
        let corrections = self.reports.back().map(|(since, _)| {
            let n = self.since_report.len();
            let w = Corrections::window(n);
            let mut means = [[0.0; 3]; Corrections::WINDOWS];
            for (mean, window) in means.iter_mut().zip(self.since_report.chunks(w)) {
                for (k, m) in mean.iter_mut().enumerate() {
                    let sum: f64 = window.iter().map(|c| c[k]).sum();
                    *m = Corrections::quantise(
                        sum / window.len() as f64,
                        self.gains.max_correction[k],
                    );
                }
            }
            Corrections {
                since: *since,
                means,
            }
        });
        self.since_report.clear();
        let positions = ActuatorState::from_reported(positions);
        self.reports.push_back((
            seq,
            Point {
                t,
                x: *x,
                positions,
            },
        ));
        if self.reports.len() > REPORTS_KEPT {
            self.reports.pop_front();
        }
        self.forget_before_reports();
        corrections
    }

    /// What the tracker did so far.
    pub fn stats(&self) -> &TrackingStats {
        &self.stats
    }

    /// The command to apply at sample `t` with the vehicle measured at `x`, when its
    /// playback gives `tau` from packet `packet` with anchor `anchor` (module docs).
    ///
    /// # Errors
    /// [`PlantError::Tracker`] if the reference becomes non-finite.
    pub fn command(
        &mut self,
        t: SimTime,
        x: &VehicleState,
        tau: &Actuation,
        packet: Option<u64>,
        anchor: Option<&PlanAnchor>,
    ) -> Result<Actuation, PlantError> {
        if packet.is_some() && packet != self.packet {
            self.packet = packet;
            self.reference = anchor.and_then(|a| self.rebuild(a, t));
            match self.reference {
                Some(_) => self.stats.anchored_packets += 1,
                None => self.stats.unanchored_packets += 1,
            }
        }
        if self.played.is_empty() {
            self.played_from = t;
        }
        self.played.push_back(*tau);
        let Some(mut r) = self.reference else {
            self.since_report.push([0.0; 3]);
            return Ok(*tau);
        };
        let (out, added) = self.correct(&r.at, x, tau);
        self.since_report.push(added);
        r.at = self.step(&r.at, tau, &r.current_ned, &r.force);
        if !r.at.x.is_finite() {
            return Err(PlantError::Tracker {
                message: format!("the tracker's reference became non-finite at {t}"),
            });
        }
        self.reference = Some(r);
        Ok(out)
    }

    /// The controller's prediction for `anchor` at `t`: its report, stepped over the
    /// commands played since under the anchor's θ̂. `None` if that report is not kept.
    fn rebuild(&self, anchor: &PlanAnchor, t: SimTime) -> Option<Reference> {
        let (_, from) = self.reports.iter().find(|(s, _)| *s == anchor.report_seq)?;
        let ts = self.sample.as_nanos();
        let skip =
            usize::try_from(from.t.as_nanos().checked_sub(self.played_from.as_nanos())? / ts)
                .ok()?;
        let n = usize::try_from(t.as_nanos().checked_sub(from.t.as_nanos())? / ts).ok()?;
        let current_ned = Vector3::from(anchor.current_ned);
        let force = Vector6::from(anchor.force);
        let mut at = *from;
        for tau in self.played.iter().skip(skip).take(n) {
            at = self.step(&at, tau, &current_ned, &force);
        }
        (at.t == t && at.x.is_finite()).then_some(Reference {
            at,
            current_ned,
            force,
        })
    }

    /// One sample of the nominal model under θ̂.
    fn step(
        &self,
        p: &Point,
        tau: &Actuation,
        current_ned: &Vector3<f64>,
        force: &Vector6<f64>,
    ) -> Point {
        let model = ModelStep {
            dynamics: &self.dynamics,
            actuators: &self.actuators,
            sample_s: self.sample.as_secs_f64(),
            rk4: self.rk4,
        };
        let (x, out) = model.sample(&p.x, &p.positions, tau, current_ned, force);
        Point {
            t: p.t + self.sample,
            x,
            positions: out.state,
        }
    }

    /// τ plus the feedback toward `reference` (module docs), and the correction added.
    fn correct(
        &mut self,
        reference: &Point,
        x: &VehicleState,
        tau: &Actuation,
    ) -> (Actuation, [f64; 3]) {
        self.stats.samples_tracked += 1;
        let (xr, g) = (&reference.x, &self.gains);
        // An exact reference adds nothing (and keeps a matched run's bits).
        if xr == x {
            return (*tau, [0.0; 3]);
        }
        let e_p = r1(&x.zeta).transpose() * (xr.eta - x.eta);
        let e_nu = xr.varpi - x.varpi;
        let correction = [
            g.surge[0] * e_p.x + g.surge[1] * e_nu[0],
            -g.pitch[0] * e_p.z + g.pitch[1] * (xr.zeta[1] - x.zeta[1]) + g.pitch[2] * e_nu[4],
            g.yaw[0] * e_p.y + g.yaw[1] * wrap_pi(xr.zeta[2] - x.zeta[2]) + g.yaw[2] * e_nu[5],
        ];
        let ti = g.integral_time_s;
        let mut out = [0.0; 3];
        for (k, c) in correction.into_iter().enumerate() {
            let max = g.max_correction[k];
            // The integral of the proportional part, kept across packets (what the model
            // misses persistently) and limited like the correction (no wind-up).
            if ti > 0.0 {
                let i = self.integral[k] + self.sample.as_secs_f64() / ti * c;
                self.integral[k] = i.clamp(-max, max);
            }
            let c = c + self.integral[k];
            let limited = c.clamp(-max, max);
            if limited != c {
                self.stats.correction_limited[k] += 1;
            }
            self.stats.correction_sum[k] += limited.abs();
            out[k] = limited;
        }
        let applied = Actuation {
            tau_x_n: tau.tau_x_n + out[0],
            tau_m_nm: tau.tau_m_nm + out[1],
            tau_n_nm: tau.tau_n_nm + out[2],
        };
        (applied, out)
    }

    /// Drop the commands played before the oldest report kept.
    fn forget_before_reports(&mut self) {
        let Some((_, oldest)) = self.reports.front() else {
            return;
        };
        let ts = self.sample.as_nanos();
        while self.played_from < oldest.t && self.played.len() > 1 {
            self.played.pop_front();
            self.played_from = SimTime::from_nanos(self.played_from.as_nanos() + ts);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::current::CurrentModel;
    use crate::vehicle::VehicleSim;
    use murmur_common::actuators::ActuatorConfig;

    const TS: SimTime = SimTime::from_millis(5);
    const H: SimTime = SimTime::from_millis(1);

    /// An anchor on report `report_seq` with θ̂ = 0.
    fn still_water_anchor(report_seq: u64) -> PlanAnchor {
        PlanAnchor {
            report_seq,
            current_ned: [0.0; 3],
            force: [0.0; 6],
        }
    }

    fn cruising() -> VehicleState {
        let mut x = VehicleState::rest();
        x.varpi[0] = 1.2;
        x
    }

    /// Flies `plant` for `samples` from a report at t = 0 with a packet anchored on it
    /// from sample 160 on (commands `tau`), with or without the tracker. Returns the
    /// largest distance from the nominal prediction over the flight, and the tracker.
    fn fly(plant_params: &VehicleParams, track: bool, samples: u64) -> (f64, Tracker) {
        let nominal = VehicleParams::prestero();
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let mut plant = VehicleSim::new(
            Dynamics::new(plant_params).unwrap(),
            cruising(),
            H,
            act,
            CurrentModel::still(),
        )
        .unwrap();
        let mut tracker = Tracker::new(&nominal, act, TS, H, TrackingConfig::default()).unwrap();
        // The nominal prediction the controller would make, by the same model.
        let shadow = Tracker::new(&nominal, act, TS, H, TrackingConfig::default()).unwrap();
        let x0 = *plant.state();
        let p0 = [0.0, 0.0, 0.0];
        assert!(tracker.on_report(0, SimTime::ZERO, &x0, p0).is_none());
        let anchor = still_water_anchor(0);
        let tau = Actuation {
            tau_x_n: 2.3,
            tau_m_nm: 0.3,
            tau_n_nm: -0.4,
        };
        let mut predicted = Point {
            t: SimTime::ZERO,
            x: x0,
            positions: ActuatorState::default(),
        };
        let mut worst: f64 = 0.0;
        for k in 0..samples {
            let t = SimTime::from_nanos(k * TS.as_nanos());
            let (packet, a) = if k >= 160 {
                (Some(0), Some(&anchor))
            } else {
                (None, None)
            };
            let applied = match track {
                true => tracker.command(t, plant.state(), &tau, packet, a).unwrap(),
                false => tau,
            };
            worst = worst.max((plant.state().eta - predicted.x.eta).norm());
            predicted = shadow.step(&predicted, &tau, &Vector3::zeros(), &Vector6::zeros());
            plant.advance_sample(t + TS, &applied).unwrap();
        }
        (worst, tracker)
    }

    #[test]
    fn a_matched_model_is_tracked_exactly_and_corrected_by_nothing() {
        let (worst, mut tracker) = fly(&VehicleParams::prestero(), true, 600);
        assert_eq!(worst, 0.0, "the prediction is the vehicle, bit for bit");
        let s = *tracker.stats();
        assert_eq!(s.anchored_packets, 1);
        assert_eq!(s.samples_tracked, 440);
        assert_eq!(s.correction_sum, [0.0; 3]);
        let c = tracker
            .on_report(1, SimTime::from_millis(3000), &cruising(), [0.0; 3])
            .unwrap();
        assert_eq!(c.since, 0);
        assert_eq!(c.means, [[0.0; 3]; Corrections::WINDOWS]);
    }

    #[test]
    fn a_buoyant_vehicle_stays_nearer_its_prediction_with_the_tracker() {
        let mut buoyant = VehicleParams::prestero();
        buoyant.buoyancy_n = 306.0;
        let (open_loop, _) = fly(&buoyant, false, 1200);
        let (tracked, mut tracker) = fly(&buoyant, true, 1200);
        assert!(open_loop > 0.3, "the model error shows: {open_loop} m");
        assert!(
            tracked < 0.5 * open_loop,
            "{tracked} m against {open_loop} m"
        );
        let s = *tracker.stats();
        assert!(s.correction_sum.iter().any(|c| *c > 0.0));
        // The report's windows carry what was added, quantised, in order.
        let c = tracker
            .on_report(1, SimTime::from_millis(6000), &cruising(), [0.0; 3])
            .unwrap();
        assert_eq!(
            c.means[0], [0.0; 3],
            "the first 150 samples played no packet"
        );
        assert!(c.means[7].iter().any(|m| *m != 0.0));
        for (k, m) in c.means.iter().flatten().enumerate() {
            let max = TrackingConfig::default().max_correction[k % 3];
            assert_eq!(*m, Corrections::quantise(*m, max), "quantised");
        }
    }

    #[test]
    fn an_anchor_on_a_report_no_longer_kept_plays_the_packet_as_it_is() {
        let p = VehicleParams::prestero();
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let mut tracker = Tracker::new(&p, act, TS, H, TrackingConfig::default()).unwrap();
        tracker.on_report(0, SimTime::ZERO, &cruising(), [0.0; 3]);
        let anchor = still_water_anchor(99);
        let tau = Actuation {
            tau_x_n: 1.0,
            ..Actuation::default()
        };
        let mut x = cruising();
        x.eta[1] = 3.0;
        let out = tracker
            .command(SimTime::from_millis(50), &x, &tau, Some(4), Some(&anchor))
            .unwrap();
        assert_eq!(out, tau);
        assert_eq!(tracker.stats().unanchored_packets, 1);
    }

    #[test]
    fn quantising_keeps_the_bound_and_the_sign() {
        assert_eq!(Corrections::quantise(5.0, 5.0), 5.0);
        assert_eq!(Corrections::quantise(-9.0, 5.0), -5.0);
        assert_eq!(Corrections::quantise(1.0, 0.0), 0.0);
        assert_eq!(Corrections::quantise(f64::NAN, 5.0), 0.0);
        let q = Corrections::quantise(0.123456, 5.0);
        assert!((q - 0.123456).abs() <= 5.0 / 32767.0 / 2.0 + 1e-15, "{q}");
    }
}
