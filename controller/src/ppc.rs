//! Packetised predictive control: the H commands of one packet, from the paper's law rolled
//! forward on the predicted trajectory (Quevedo & Nešić, "Robust stability of packetized
//! predictive control of nonlinear systems with disturbances and Markovian packet
//! losses", Automatica 48, 2012; here the "controller" whose future values fill the packet
//! is the law (17) itself).
//!
//! [`PacketPlanner::plan`], from the predicted state x̂(t₀) at the packet's first
//! application time t₀ and the law's states (ᾱ, β, Ŵ, ε̂) at t₀, for every sample
//! t = t₀ + kT_s, k = 0 .. HΔ/T_s − 1, in this order:
//! 1. the law steps on x̂(t): τ̌(t) and its states advance along the predicted trajectory;
//! 2. at a command instant t = t₀ + jΔ, command j is τ̌(t), clipped (if configured) to what
//!    the actuators can produce at the predicted surge speed through the water
//!    ([`ActuatorModel::authority`](murmur_plant::actuators::ActuatorModel::authority));
//!    between command instants the command is held, as the vehicle's playback buffer holds
//!    it;
//! 3. the predictor advances x̂ by one sample with the held command (its actuator model
//!    saturates and rate-limits it exactly as the vehicle will); with the anti-windup
//!    option the law's adaptive laws (19)-(20) are held on the next sample if this one
//!    saturated ([`PacketPlanner::with_adaptation_freeze`]).
//!
//! The law's states are copied out ([`Plan::snapshots`]) at the instants the caller asks
//! for (the next sensor samples), so the next packet can restart the law from where this
//! one left it.

use crate::law::{ControlError, ControlLaw};
use crate::predictor::{PredictError, PredictedState, Predictor};
use murmur_common::controller_model::CommandSampling;
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;

/// Why a packet could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// H = 0, or Δ not a positive multiple of T_s.
    #[error("a packet needs H ≥ 1 commands spaced by a positive multiple of T_s = {sample} (got H = {commands}, Δ = {spacing})")]
    Shape {
        /// H.
        commands: usize,
        /// Δ.
        spacing: SimTime,
        /// T_s.
        sample: SimTime,
    },
    /// The law failed on the predicted trajectory (e.g. the predicted s left the funnel).
    #[error("law on the predicted trajectory: {0}")]
    Law(#[from] ControlError),
    /// The prediction diverged.
    #[error(transparent)]
    Predict(#[from] PredictError),
}

/// A planned packet.
#[derive(Debug, Clone)]
pub struct Plan {
    /// τ_j, j = 0..H−1.
    pub taus: Vec<Actuation>,
    /// The predicted state at each command instant t₀ + jΔ.
    pub states: Vec<PredictedState>,
    /// The predicted state at the end t₀ + HΔ.
    pub end: PredictedState,
    /// The law's states at the requested instants.
    pub snapshots: Vec<(SimTime, ControlLaw)>,
    /// The law's states at the instants `ahead_at` asked for ([`PacketPlanner::resume`]).
    pub ahead: Vec<(SimTime, ControlLaw)>,
    /// Every planned sample: the predicted state at its start and the command held over it
    /// (the law stepped on each); empty unless asked for ([`PacketPlanner::resume`]).
    pub trail: Vec<(PredictedState, Actuation)>,
    /// The axes [X, M, N] the prediction saturated on, per sample of [`Plan::trail`].
    pub saturation: Vec<[bool; 3]>,
    /// Planned samples on which each axis [X, M, N] saturated.
    pub saturated_samples: [u64; 3],
}

impl Plan {
    /// Nothing planned yet, from `start`.
    pub fn starting_at(start: PredictedState) -> Self {
        Self {
            taus: Vec::new(),
            states: Vec::new(),
            end: start,
            snapshots: Vec::new(),
            ahead: Vec::new(),
            trail: Vec::new(),
            saturation: Vec::new(),
            saturated_samples: [0; 3],
        }
    }
}

/// Produces the H commands of a packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacketPlanner {
    commands: usize,
    spacing: SimTime,
    sample: SimTime,
    clip: bool,
    freeze_when_saturated: bool,
    sampling: CommandSampling,
}

impl PacketPlanner {
    /// H commands spaced by Δ = `spacing`, for sample time `sample`; `clip` clips each τ to
    /// the actuators' authority.
    ///
    /// # Errors
    /// [`PlanError::Shape`] if H = 0 or Δ is not a positive multiple of T_s.
    pub fn new(
        commands: usize,
        spacing: SimTime,
        sample: SimTime,
        clip: bool,
    ) -> Result<Self, PlanError> {
        if commands == 0
            || sample == SimTime::ZERO
            || spacing < sample
            || !spacing.as_nanos().is_multiple_of(sample.as_nanos())
        {
            return Err(PlanError::Shape {
                commands,
                spacing,
                sample,
            });
        }
        Ok(Self {
            commands,
            spacing,
            sample,
            clip,
            freeze_when_saturated: false,
            sampling: CommandSampling::Instant,
        })
    }

    /// What each command is taken from ([`CommandSampling`]): with `"interval-mean"` the
    /// law flies the model at every sample (step 3 with τ̌ itself, not the held command)
    /// and command j is the mean of τ̌ over [t₀ + jΔ, t₀ + (j+1)Δ).
    pub fn with_sampling(mut self, sampling: CommandSampling) -> Self {
        self.sampling = sampling;
        self
    }

    /// Anti-windup: hold the law's adaptive laws (19)-(20) on every sample that follows a
    /// predicted actuator saturation ([`ControlLaw::freeze_adaptation`]).
    pub fn with_adaptation_freeze(mut self, on: bool) -> Self {
        self.freeze_when_saturated = on;
        self
    }

    /// True if the planner freezes the adaptation after a saturated sample.
    pub fn freezes_adaptation(&self) -> bool {
        self.freeze_when_saturated
    }

    /// H.
    pub fn commands(&self) -> usize {
        self.commands
    }

    /// Δ.
    pub fn spacing(&self) -> SimTime {
        self.spacing
    }

    /// The samples HΔ / T_s a packet covers.
    pub fn samples(&self) -> u64 {
        self.spacing.as_nanos() / self.sample.as_nanos() * self.commands as u64
    }

    /// The span HΔ a packet covers.
    pub fn span(&self) -> SimTime {
        SimTime::from_nanos(self.spacing.as_nanos() * self.commands as u64)
    }

    /// τ̌ clipped (if configured) to what the actuators produce at the predicted surge speed
    /// through the water at `s`.
    fn clipped(
        &self,
        mut tau: nalgebra::Vector3<f64>,
        s: &PredictedState,
        predictor: &Predictor,
    ) -> nalgebra::Vector3<f64> {
        if self.clip {
            let (nu_r, _) =
                murmur_plant::current::relative_velocity(&s.x, &predictor.estimate().current_ned);
            let max = predictor.actuators().authority(nu_r[0]);
            for i in 0..3 {
                tau[i] = tau[i].clamp(-max[i], max[i]);
            }
        }
        tau
    }

    /// Roll `law` forward from `start` (at t₀ = `start.t`) for HΔ (steps 1–3 of the module
    /// docs); the law is left at t₀ + HΔ. `snapshot_at(t)` says at which samples to copy
    /// the law's states out (before the law steps at t, i.e. the states at t).
    ///
    /// # Errors
    /// [`PlanError::Law`] if the law fails on the predicted state, [`PlanError::Predict`]
    /// if the prediction diverges.
    pub fn plan(
        &self,
        law: &mut ControlLaw,
        predictor: &Predictor,
        start: &PredictedState,
        snapshot_at: &dyn Fn(SimTime) -> bool,
    ) -> Result<Plan, PlanError> {
        self.resume(law, predictor, Plan::starting_at(*start), snapshot_at, None)
    }

    /// [`Self::plan`] continued from a partial `plan`: its commands so far cover the
    /// samples before the next command instant, its `end` is the predicted state there and
    /// `law` is at that sample ([`Plan::starting_at`] for a whole packet). With `ahead_at`
    /// it also records the trail of every planned sample ([`Plan::trail`]) and the law's
    /// states at the samples it names (into [`Plan::ahead`], apart from
    /// [`Plan::snapshots`]).
    ///
    /// # Errors
    /// As [`Self::plan`].
    pub fn resume(
        &self,
        law: &mut ControlLaw,
        predictor: &Predictor,
        mut plan: Plan,
        snapshot_at: &dyn Fn(SimTime) -> bool,
        ahead_at: Option<&dyn Fn(SimTime) -> bool>,
    ) -> Result<Plan, PlanError> {
        let per_command = self.spacing.as_nanos() / self.sample.as_nanos();
        let samples = self.samples();
        let done = plan.taus.len() as u64 * per_command;
        plan.taus
            .reserve(self.commands.saturating_sub(plan.taus.len()));
        plan.states
            .reserve(self.commands.saturating_sub(plan.states.len()));
        if ahead_at.is_some() {
            let more = usize::try_from(samples.saturating_sub(done)).unwrap_or(0);
            plan.trail.reserve(more);
            plan.saturation.reserve(more);
        }
        let mut s = plan.end;
        let mut held = plan.taus.last().copied().unwrap_or_default();
        let mean = self.sampling == CommandSampling::IntervalMean;
        let mut sum = nalgebra::Vector3::zeros();
        for k in done..samples {
            if snapshot_at(s.t) {
                plan.snapshots.push((s.t, law.clone()));
            }
            if ahead_at.is_some_and(|at| at(s.t)) {
                plan.ahead.push((s.t, law.clone()));
            }
            let out = law.step(s.t, &s.x)?;
            let at_command = k % per_command == 0;
            if at_command {
                plan.states.push(s);
                sum = nalgebra::Vector3::zeros();
            }
            // "instant": τ̌ at the command instant, held; "interval-mean": τ̌ flown at every
            // sample, the command its mean once the interval is complete.
            if at_command || mean {
                let tau = self.clipped(out.tau_check, &s, predictor);
                held = Actuation::from_vector(&tau);
                if !mean {
                    plan.taus.push(held);
                } else {
                    sum += tau;
                    if (k + 1) % per_command == 0 {
                        plan.taus
                            .push(Actuation::from_vector(&(sum / per_command as f64)));
                    }
                }
            }
            let (next, act) = predictor.step_sample(&s, &held)?;
            let sat = act.saturated.as_array();
            for (n, on) in plan.saturated_samples.iter_mut().zip(sat) {
                *n += u64::from(on);
            }
            if ahead_at.is_some() {
                plan.trail.push((s, held));
                plan.saturation.push(sat);
            }
            if self.freeze_when_saturated {
                law.freeze_adaptation(act.saturated.any());
            }
            s = next;
        }
        plan.end = s;
        Ok(plan)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use murmur_common::config::Scenario;
    use murmur_common::controller_model::ObserverConfig;
    use murmur_common::state::VehicleState;
    use murmur_plant::actuators::ActuatorModel;
    use murmur_plant::current::CurrentModel;
    use murmur_plant::vehicle::VehicleSim;
    use murmur_plant::Dynamics;

    fn paper() -> Scenario {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/paper.toml"
        ))
        .unwrap();
        Scenario::from_toml_str(&text).unwrap()
    }

    /// The REMUS 100's actuators, a matched predictor with them, and the paper's start at
    /// 1.5 m/s.
    fn remus_at_1_5_m_s(s: &Scenario) -> (ActuatorModel, Predictor, PredictedState) {
        let p = s.vehicle.params().unwrap();
        let act =
            ActuatorModel::new(&murmur_common::actuators::ActuatorConfig::remus100()).unwrap();
        let pred = Predictor::new(
            &p,
            act,
            s.time.sample(),
            s.time.plant_step(),
            ObserverConfig::default(),
        )
        .unwrap();
        let mut x0 = s.initial.state();
        x0.varpi[0] = 1.5;
        let start = PredictedState {
            t: SimTime::ZERO,
            x: x0,
            positions: Default::default(),
        };
        (act, pred, start)
    }

    /// With a matched model and a zero delay, a packet of H commands spaced by T_s is the
    /// law run against the plant itself: the plan's commands are exactly the closed loop's.
    #[test]
    fn a_packet_is_the_closed_loop_of_the_law_on_a_matched_model() {
        let s = paper();
        let p = s.vehicle.params().unwrap();
        let ts = s.time.sample();
        let mut law = ControlLaw::new(&s.controller, &s.reference, &p, ts).unwrap();
        let mut law_ref = law.clone();
        let pred = Predictor::new(
            &p,
            ActuatorModel::Ideal,
            ts,
            s.time.plant_step(),
            ObserverConfig::default(),
        )
        .unwrap();
        let planner = PacketPlanner::new(40, ts, ts, false).unwrap();
        let x0 = s.initial.state();
        let start = PredictedState {
            t: SimTime::ZERO,
            x: x0,
            positions: Default::default(),
        };
        let plan = planner
            .plan(&mut law, &pred, &start, &|t| t == SimTime::from_millis(100))
            .unwrap();
        let mut sim = VehicleSim::new(
            Dynamics::new(&p).unwrap(),
            x0,
            s.time.plant_step(),
            ActuatorModel::Ideal,
            CurrentModel::still(),
        )
        .unwrap();
        for (j, tau) in plan.taus.iter().enumerate() {
            let t = SimTime::from_nanos(j as u64 * ts.as_nanos());
            let out = law_ref.step(t, sim.state()).unwrap();
            assert_eq!(Actuation::from_vector(&out.tau_check), *tau, "command {j}");
            assert_eq!(plan.states[j].x, *sim.state());
            sim.advance_sample(t + ts, tau).unwrap();
        }
        assert_eq!(plan.end.x, *sim.state());
        assert_eq!(plan.snapshots.len(), 1);
        assert_eq!(plan.snapshots[0].0, SimTime::from_millis(100));
        let _ = VehicleState::rest();
    }

    #[test]
    fn commands_are_held_between_instants_and_clipped_to_authority() {
        let s = paper();
        let p = s.vehicle.params().unwrap();
        let ts = s.time.sample();
        let mut law = ControlLaw::new(&s.controller, &s.reference, &p, ts).unwrap();
        let (act, pred, start) = remus_at_1_5_m_s(&s);
        let planner = PacketPlanner::new(5, SimTime::from_millis(50), ts, true).unwrap();
        let plan = planner.plan(&mut law, &pred, &start, &|_| false).unwrap();
        assert_eq!(plan.taus.len(), 5);
        assert_eq!(plan.end.t, SimTime::from_millis(250));
        // The paper's gains ask for kN m; the fins give a few N m at 1.5 m/s.
        for (tau, st) in plan.taus.iter().zip(&plan.states) {
            let max = act.authority(st.x.varpi[0]);
            assert!(tau.tau_m_nm.abs() <= max[1] + 1e-12 && tau.tau_n_nm.abs() <= max[2] + 1e-12);
        }
        assert!(plan.saturated_samples[1] > 0);
        assert!(PacketPlanner::new(5, SimTime::from_millis(7), ts, true).is_err());
        assert!(PacketPlanner::new(0, ts, ts, true).is_err());
    }

    /// With `"interval-mean"` the law flies the model at every sample: its trajectory is
    /// the one of a packet spaced by T_s, and each command is the mean of ten of those.
    #[test]
    fn an_interval_mean_command_is_the_mean_of_the_law_flown_at_every_sample() {
        let s = paper();
        let p = s.vehicle.params().unwrap();
        let ts = s.time.sample();
        let (_, pred, start) = remus_at_1_5_m_s(&s);
        let law = ControlLaw::new(&s.controller, &s.reference, &p, ts).unwrap();
        let every = PacketPlanner::new(60, ts, ts, true).unwrap();
        let fine = every
            .plan(&mut law.clone(), &pred, &start, &|_| false)
            .unwrap();
        let mean = PacketPlanner::new(6, SimTime::from_millis(50), ts, true)
            .unwrap()
            .with_sampling(CommandSampling::IntervalMean);
        let coarse = mean
            .plan(&mut law.clone(), &pred, &start, &|_| false)
            .unwrap();
        assert_eq!(coarse.end.x, fine.end.x, "the same trajectory");
        assert_eq!(coarse.taus.len(), 6);
        for (j, tau) in coarse.taus.iter().enumerate() {
            let ten = &fine.taus[10 * j..10 * (j + 1)];
            let m = ten
                .iter()
                .map(|t| t.as_vector())
                .sum::<nalgebra::Vector3<f64>>()
                / 10.0;
            assert!((tau.as_vector() - m).norm() < 1e-12, "command {j}");
            assert_eq!(coarse.states[j].x, fine.states[10 * j].x);
        }
        // The commands are not the instants' own (the law moves within a Δ).
        let instant = PacketPlanner::new(6, SimTime::from_millis(50), ts, true).unwrap();
        let held = instant
            .plan(&mut law.clone(), &pred, &start, &|_| false)
            .unwrap();
        assert_ne!(held.taus, coarse.taus);
    }
}
