//! The predictor: the controller's own model of the vehicle, rolled forward from the last
//! state received to the time its next command takes effect, corrected by a residual
//! observer.
//!
//! murmur-controller depends on murmur-plant's pure library for this: the model is the
//! plant's [`Dynamics`] built from the controller's own parameters (`[controller.model]`),
//! integrated by the plant's [`ModelStep`] (RK4) with its [`ActuatorModel`] and
//! [`VehicleField`] (no node, channel or endpoint code). The control law itself still
//! uses M alone (Assumption 1); only the predictor uses the model.
//!
//! **Prediction** ([`Predictor::predict`]). From a measured x(t_s) and actuator positions,
//! for each sample k of length T_s: the command τ_k the vehicle applies (known to the
//! controller: it mirrors the vehicle's playback buffer), allocated and limited by the
//! controller's actuator model at the predicted u_r, then RK4 steps of the model
//!
//! M̂ ν̇_r = Ĉ(ν_r) + Ĝ(ζ) + τ_act(ν_r) + d̂,  ν_r = ν − [R1ᵀ v̂_c; 0],  η̇ = R1 v,
//!
//! (the plant's model of `murmur_plant::current`, with the controller's parameters). With
//! d̂ = 0, v̂_c = 0 and the controller's model equal to the plant, this is the plant's own
//! computation, so the prediction is **exact to the last bit** (tested).
//!
//! **Residual observer** ([`Predictor::observe`]). What the model misses is lumped into
//! θ = [v̂_c (NED current, 3); d̂ (body generalised force [X, Y, Z, K, M, N], 6)], taken as
//! constant. At each new measurement x_m(t_m), the previous measurement x_p(t_p) is
//! predicted forward with the commands the vehicle really applied (known from the sensor
//! report) to x̂(t_m; θ̂). With the residual
//!
//! r = W^{1/2} (x_m ⊖ x̂(t_m; θ̂))  (⊖: angles wrapped; W = diag(σ⁻²) per state group,
//! with roll φ and p weighted 0 unless a roll moment is estimated),
//!
//! the sensitivity J = W^{1/2} ∂x̂(t_m; θ)/∂θ at θ̂ by forward differences (one extra
//! prediction per component), and a prior Λ = diag(p⁻²) on the step, one damped
//! Gauss–Newton (Levenberg–Marquardt) step
//!
//! Δθ = (JᵀJ + Λ)⁻¹ Jᵀ r,  θ̂ ← clamp(θ̂ + k_o Δθ, ±b)
//!
//! is taken (k_o ∈ (0, 1] the observer gain). This is a moving-horizon disturbance
//! observer driven by the residual between predicted and measured state: with k_o = 1 and a
//! truly constant θ in a linear model one step removes the residual; k_o < 1 averages the
//! state-dependent part of a parameter mismatch over several measurements. The current is
//! estimated separately from the force because a current changes the kinematics
//! (η̇ = R1 ν_r + v_c) without any force, which a body force can only mimic through a
//! drifting sway/heave velocity and its drag; a body force covers buoyancy, drag and lift
//! mismatch. Why not the adaptive networks' own estimate Ŵᵀ Ω: they learn the law's lumped
//! F along the *predicted* trajectory, i.e. the controller's model, not the plant.
//!
//! **Memo** (off by default; [`Predictor::with_memo`]). Every sample step under θ̂ can be
//! remembered by the exact bits of its inputs ([`crate::memo`]), so a sample predicted
//! again (the observer's prediction retracing a packet's) costs a look-up and gives the
//! same bits. Since the command grid and the replay of the last plan, only about one step
//! in five repeats, and a look-up plus an insert into a table larger than the cache cost
//! more wall time than the steps they save: the acoustic runs were 12–19 % faster without it
//! (`docs/speed.md`), so it is off.
//!
//! ```
//! use murmur_common::actuators::ActuatorConfig;
//! use murmur_common::controller_model::ObserverConfig;
//! use murmur_common::params::VehicleParams;
//! use murmur_common::{Actuation, SimTime, VehicleState};
//! use murmur_controller::predictor::{PredictedState, Predictor};
//! use murmur_plant::{actuators::ActuatorModel, current::CurrentModel, vehicle::VehicleSim, Dynamics};
//!
//! let p = VehicleParams::prestero();
//! let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
//! let (ts, h) = (SimTime::from_millis(5), SimTime::from_millis(1));
//! let mut x0 = VehicleState::rest();
//! x0.varpi[0] = 1.2;
//! let mut plant = VehicleSim::new(Dynamics::new(&p).unwrap(), x0, h, act, CurrentModel::still()).unwrap();
//! let taus = vec![Actuation { tau_x_n: 2.5, tau_m_nm: 0.3, tau_n_nm: -0.5 }; 200];
//! for (k, tau) in taus.iter().enumerate() {
//!     plant.advance_sample(SimTime::from_millis(5 * (k as u64 + 1)), tau).unwrap();
//! }
//! // One second ahead with the same commands: the matched model is the plant, bit for bit.
//! let pred = Predictor::new(&p, act, ts, h, ObserverConfig::default()).unwrap();
//! let start = PredictedState { t: SimTime::ZERO, x: x0, positions: Default::default() };
//! assert_eq!(pred.predict(&start, &taus).unwrap().x, *plant.state());
//! ```

use crate::memo::{StepKey, StepMemo};
use murmur_common::controller_model::{JacobianStep, ObserverConfig};
use murmur_common::math::wrap_pi;
use murmur_common::params::VehicleParams;
use murmur_common::state::{Actuation, VehicleState};
use murmur_common::time::SimTime;
use murmur_plant::actuators::{ActuatorModel, ActuatorOutput, ActuatorState};
use murmur_plant::dynamics::VectorField;
use murmur_plant::vehicle::{ModelStep, VehicleField};
use murmur_plant::{steps_per_sample, Dynamics, PlantError};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};
use std::borrow::Cow;

/// Why a prediction failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PredictError {
    /// The controller's model could not be built.
    #[error("controller model: {0}")]
    Model(#[from] PlantError),
    /// The sample time is not a positive multiple of the integration step.
    #[error("the sample time {sample} must be a positive multiple of the step {step}")]
    Step {
        /// T_s.
        sample: SimTime,
        /// The RK4 step.
        step: SimTime,
    },
    /// The predicted state became non-finite.
    #[error("the predicted state became non-finite at {t}")]
    NonFinite {
        /// When.
        t: SimTime,
    },
    /// A model coefficient the observer was asked to estimate cannot be.
    #[error("observer coefficient: {0}")]
    Coefficient(String),
}

/// The most model coefficients θ holds ([`ObserverConfig::MAX_COEFFICIENTS`]).
pub const MAX_COEFFICIENTS: usize = ObserverConfig::MAX_COEFFICIENTS;

/// θ: what the model misses (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Disturbance {
    /// v̂_c, the current, NED, m/s.
    pub current_ned: Vector3<f64>,
    /// d̂, a generalised force [X, Y, Z, K, M, N] in body axes, N and N m.
    pub force: Vector6<f64>,
    /// Δĉ: corrections to the model coefficients of [`ObserverConfig::coefficients`], in
    /// their order and units (zero past the last one listed).
    pub coefficients: [f64; MAX_COEFFICIENTS],
}

impl Disturbance {
    fn get(&self, k: usize) -> f64 {
        match k {
            0..3 => self.current_ned[k],
            3..9 => self.force[k - 3],
            _ => self.coefficients[k - 9],
        }
    }

    fn set(&mut self, k: usize, v: f64) {
        match k {
            0..3 => self.current_ned[k] = v,
            3..9 => self.force[k - 3] = v,
            _ => self.coefficients[k - 9] = v,
        }
    }
}

/// A state of the predicted trajectory: the vehicle and its actuator positions at `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedState {
    /// When.
    pub t: SimTime,
    /// The vehicle's state.
    pub x: VehicleState,
    /// The actuator positions held over the sample before `t`.
    pub positions: ActuatorState,
}

/// What one observer update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverReport {
    /// ‖η_m − η̂‖ before the update, m.
    pub position_residual_m: f64,
    /// ‖v_m − v̂‖ before the update, m/s.
    pub velocity_residual_m_s: f64,
    /// θ̂ after the update.
    pub estimate: Disturbance,
}

/// The controller's model of the vehicle with the residual observer's estimate.
#[derive(Debug, Clone)]
pub struct Predictor {
    dynamics: Dynamics,
    actuators: ActuatorModel,
    step: SimTime,
    sample: SimTime,
    steps_per_sample: u64,
    observer: ObserverConfig,
    estimate: Disturbance,
    /// One RK4 step per sample instead of `steps_per_sample` (the observer's Jacobian).
    coarse: bool,
    /// The exact memo of sample steps under θ̂ ([`crate::memo`]); `None` for the coarse
    /// copy of the observer's Jacobian.
    memo: Option<StepMemo>,
    /// Force components [X, Y, Z, K, M, N] set from outside (the vehicle's onboard
    /// estimate), which the observer leaves alone.
    external_force: [bool; 6],
    /// The model's parameters before any coefficient correction.
    nominal: VehicleParams,
    /// The estimated coefficients ([`ObserverConfig::coefficients`]) and their nominal
    /// values.
    coefficients: Vec<(String, f64)>,
    /// The corrections `dynamics` was built with (θ̂'s `coefficients`).
    built_for: [f64; MAX_COEFFICIENTS],
    /// With [`ObserverConfig::process_noise`]: the covariance of θ̂ after the last report,
    /// over the components it was fitted in (their indices in θ).
    covariance: Option<(Vec<usize>, DMatrix<f64>)>,
    /// The current comes from outside ([`Self::with_external_current`]).
    external_current: bool,
}

/// A residual Jacobian (12 × active components) and its prior weights.
type Jacobian = (DMatrix<f64>, DVector<f64>);

/// What one report's fit is made on: the previous measurement, the commands applied since,
/// and the new measurement ([`Predictor::observe`]).
#[derive(Clone, Copy)]
struct Window<'a> {
    from: &'a PredictedState,
    taus: &'a [Actuation],
    measured: &'a VehicleState,
}

/// One report's fit with a random walk for θ ([`ObserverConfig::process_noise`]).
struct Fit {
    /// P⁻⁻¹, the prior's information.
    information: DMatrix<f64>,
    /// θ̂⁻, the estimate before the report, over the fitted components.
    anchor: DVector<f64>,
    /// JᵀJ + P⁻⁻¹ at the last linearisation.
    last_normal: Option<DMatrix<f64>>,
}

/// The strided predictions of the observer's Jacobian ([`Predictor::strided`]): per
/// stride, the command at its start and the stride's length, s.
struct Strided {
    strides: Vec<(Actuation, f64)>,
}

impl Strided {
    /// The state at the end of the strides from `from` under `d`: each stride one sample
    /// of its length, its command allocated at the stride's start ([`ModelStep::sample`]
    /// with one RK4 step).
    fn predict(
        &self,
        p: &Predictor,
        from: &PredictedState,
        d: &Disturbance,
    ) -> Result<VehicleState, PredictError> {
        let (mut x, mut positions, mut t) = (from.x, from.positions, from.t);
        let dynamics = p.dynamics_for(d)?;
        for (tau, h_s) in &self.strides {
            let model = ModelStep {
                dynamics: &dynamics,
                actuators: &p.actuators,
                sample_s: *h_s,
                rk4: (*h_s, 1),
            };
            let (next, out) = model.sample(&x, &positions, tau, &d.current_ned, &d.force);
            (x, positions) = (next, out.state);
            t += SimTime::from_secs_f64(*h_s).unwrap_or(SimTime::ZERO);
            if !x.is_finite() {
                return Err(PredictError::NonFinite { t });
            }
        }
        Ok(x)
    }
}

impl Predictor {
    /// The controller's model with parameters `params` and `actuators`, predicting per
    /// sample `sample` with RK4 steps `step` (use the plant's step for an exact match).
    ///
    /// # Errors
    /// [`PredictError::Model`] for bad parameters, [`PredictError::Step`] if `sample` is
    /// not a positive multiple of `step`, [`PredictError::Coefficient`] for a coefficient
    /// of `observer` that is not a nonzero parameter of `params` (or one too many).
    pub fn new(
        params: &VehicleParams,
        actuators: ActuatorModel,
        sample: SimTime,
        step: SimTime,
        observer: ObserverConfig,
    ) -> Result<Self, PredictError> {
        let Some(steps_per_sample) = steps_per_sample(sample, step) else {
            return Err(PredictError::Step { sample, step });
        };
        if let Some(e) = observer.validate_coefficients(params).into_iter().next() {
            return Err(PredictError::Coefficient(e.to_string()));
        }
        let coefficients = (observer.coefficients.iter())
            .filter_map(|n| params.get(n).map(|x| (n.clone(), x)))
            .collect();
        Ok(Self {
            dynamics: Dynamics::new(params)?,
            actuators,
            step,
            sample,
            steps_per_sample,
            observer,
            estimate: Disturbance::default(),
            coarse: false,
            memo: None,
            external_force: [false; 6],
            external_current: false,
            nominal: params.clone(),
            coefficients,
            built_for: [0.0; MAX_COEFFICIENTS],
            covariance: None,
        })
    }

    /// The model under θ's coefficient corrections `d.coefficients`: the one kept for θ̂,
    /// or one built for `d` (the observer's perturbed θ).
    fn dynamics_for(&self, d: &Disturbance) -> Result<Cow<'_, Dynamics>, PredictError> {
        if d.coefficients == self.built_for {
            return Ok(Cow::Borrowed(&self.dynamics));
        }
        Ok(Cow::Owned(self.build(&d.coefficients)?))
    }

    /// The nominal model with coefficient corrections `delta`.
    fn build(&self, delta: &[f64; MAX_COEFFICIENTS]) -> Result<Dynamics, PredictError> {
        let values = (self.coefficients.iter().zip(delta))
            .map(|((name, nominal), d)| (name.as_str(), nominal + d));
        let params = (self.nominal.with_values(values))
            .map_err(|e| PredictError::Coefficient(e.to_string()))?;
        Ok(Dynamics::new(&params)?)
    }

    /// Rebuild the model for θ̂'s coefficients if they moved; a model that cannot be built
    /// (a non-finite correction) keeps the last one and its corrections.
    fn sync_model(&mut self) {
        if self.estimate.coefficients == self.built_for {
            return;
        }
        match self.build(&self.estimate.coefficients) {
            Ok(d) => {
                self.dynamics = d;
                self.built_for = self.estimate.coefficients;
            }
            Err(_) => self.estimate.coefficients = self.built_for,
        }
    }

    /// The estimated coefficients of the model, each with its nominal value and θ̂'s
    /// correction: `(name, nominal, Δ)`.
    pub fn coefficient_estimates(&self) -> Vec<(String, f64, f64)> {
        (self.coefficients.iter().zip(self.estimate.coefficients))
            .map(|((n, x), d)| (n.clone(), *x, d))
            .collect()
    }

    /// With (`true`) or without (`false`, the default) the memo of sample steps
    /// ([`crate::memo`]); results are the same bits either way, only the time differs.
    pub fn with_memo(mut self, on: bool) -> Self {
        self.memo = on.then(StepMemo::default);
        self
    }

    /// The force components [X, Y, Z, K, M, N] that come from outside (the vehicle's
    /// onboard estimate, [`Predictor::set_estimate`]): the observer fits only the others and
    /// the current.
    pub fn with_external_force_axes(mut self, axes: [bool; 6]) -> Self {
        self.external_force = axes;
        self
    }

    /// The force components set from outside ([`Self::with_external_force_axes`]).
    pub fn external_force_axes(&self) -> [bool; 6] {
        self.external_force
    }

    /// The current comes from outside (the vehicle's water track, [`Self::set_estimate`]):
    /// the observer fits only the force components.
    pub fn with_external_current(mut self, on: bool) -> Self {
        self.external_current = on;
        self
    }

    /// True if the current is set from outside ([`Self::with_external_current`]).
    pub fn external_current(&self) -> bool {
        self.external_current
    }

    /// θ̂, the observer's current estimate.
    pub fn estimate(&self) -> &Disturbance {
        &self.estimate
    }

    /// Replace θ̂ (the model follows its coefficient corrections).
    pub fn set_estimate(&mut self, d: Disturbance) {
        self.estimate = d;
        self.sync_model();
    }

    /// The controller's actuator model.
    pub fn actuators(&self) -> &ActuatorModel {
        &self.actuators
    }

    /// T_s.
    pub fn sample(&self) -> SimTime {
        self.sample
    }

    /// One sample from `s` with command `tau` under the estimate θ̂.
    ///
    /// # Errors
    /// [`PredictError::NonFinite`] if the state diverges.
    pub fn step_sample(
        &self,
        s: &PredictedState,
        tau: &Actuation,
    ) -> Result<(PredictedState, ActuatorOutput), PredictError> {
        self.step_with(&self.dynamics, s, tau, &self.estimate)
    }

    /// One sample under `d` with the model `dynamics` (the one of `d`'s coefficients).
    fn step_with(
        &self,
        dynamics: &Dynamics,
        s: &PredictedState,
        tau: &Actuation,
        d: &Disturbance,
    ) -> Result<(PredictedState, ActuatorOutput), PredictError> {
        let t = s.t + self.sample;
        // Only steps under θ̂ repeat (the Jacobian's perturbed θ do not): memoise those.
        let memo = (self.memo.as_ref())
            .filter(|_| *d == self.estimate)
            .map(|m| (m, StepKey::new(s, tau, d)));
        if let Some((x, out)) = memo.as_ref().and_then(|(m, k)| m.get(k)) {
            return Ok((
                PredictedState {
                    t,
                    x,
                    positions: out.state,
                },
                out,
            ));
        }
        let sample_s = self.sample.as_secs_f64();
        let model = ModelStep {
            dynamics,
            actuators: &self.actuators,
            sample_s,
            rk4: match self.coarse {
                true => (sample_s, 1),
                false => (self.step.as_secs_f64(), self.steps_per_sample),
            },
        };
        let (x, out) = model.sample(&s.x, &s.positions, tau, &d.current_ned, &d.force);
        if !x.is_finite() {
            return Err(PredictError::NonFinite { t });
        }
        if let Some((m, k)) = memo {
            m.insert(k, (x, out));
        }
        Ok((
            PredictedState {
                t,
                x,
                positions: out.state,
            },
            out,
        ))
    }

    /// This predictor integrating one RK4 step per sample (for the observer's Jacobian
    /// with `jacobian = "sample-step"`).
    fn coarse(&self) -> Self {
        Self {
            coarse: true,
            memo: None,
            ..self.clone()
        }
    }

    /// From `start` over one sample per command in `taus` (τ_k applied over
    /// [t + kT_s, t + (k+1)T_s)), under θ̂.
    ///
    /// # Errors
    /// [`PredictError::NonFinite`] if the state diverges.
    pub fn predict(
        &self,
        start: &PredictedState,
        taus: &[Actuation],
    ) -> Result<PredictedState, PredictError> {
        self.predict_with(start, taus, &self.estimate)
    }

    fn predict_with(
        &self,
        start: &PredictedState,
        taus: &[Actuation],
        d: &Disturbance,
    ) -> Result<PredictedState, PredictError> {
        let mut s = *start;
        let dynamics = self.dynamics_for(d)?;
        for tau in taus {
            s = self.step_with(&dynamics, &s, tau, d)?.0;
        }
        Ok(s)
    }

    /// The observer update (module docs): `from` is the previous measurement (with its
    /// actuator positions), `taus` the commands the vehicle applied from then on, one per
    /// sample, and `measured` the new measurement at `from.t + taus.len() T_s`.
    ///
    /// # Errors
    /// [`PredictError::NonFinite`] if a prediction diverges (θ̂ is then unchanged).
    pub fn observe(
        &mut self,
        from: &PredictedState,
        taus: &[Actuation],
        measured: &VehicleState,
    ) -> Result<ObserverReport, PredictError> {
        let base = self.predict_with(from, taus, &self.estimate)?;
        let report = ObserverReport {
            position_residual_m: (measured.eta - base.x.eta).norm(),
            velocity_residual_m_s: (measured.v() - base.x.v()).norm(),
            estimate: self.estimate,
        };
        let o = &self.observer;
        let active: Vec<usize> = (0..9 + self.coefficients.len())
            .filter(|&k| match k {
                0..3 => !self.external_current,
                3..9 => !self.external_force[k - 3],
                _ => true,
            })
            .filter(|&k| match k {
                0 | 1 => o.estimate_current,
                2 => o.estimate_current && o.vertical_current,
                6 => o.estimate_force && o.roll_moment,
                3..9 => o.estimate_force,
                _ => true,
            })
            .collect();
        if !o.enabled || active.is_empty() || taus.is_empty() {
            return Ok(report);
        }
        let mut base = base;
        let iterations = o.iterations.max(1);
        // With a random walk for θ, the fit's prior is the last covariance grown by a
        // report's process noise, centred on the estimate before this report.
        let mut fit = o.process_noise.map(|q| Fit {
            information: self.predicted_information(&active, q),
            anchor: DVector::from_iterator(
                active.len(),
                active.iter().map(|&k| self.estimate.get(k)),
            ),
            last_normal: None,
        });
        let window = Window {
            from,
            taus,
            measured,
        };
        // With `relinearise = false`, the first iteration's Jacobian serves them all.
        let mut chord = None;
        for i in 0..iterations {
            let stepped =
                self.gauss_newton_step(&window, &base, &active, &mut chord, fit.as_mut())?;
            if !stepped {
                break;
            }
            // The prediction at the new θ̂ is only needed by a next iteration.
            if i + 1 < iterations {
                base = self.predict_with(from, taus, &self.estimate)?;
            }
        }
        if let Some(fit) = fit {
            // P⁺ = (JᵀJ + P⁻⁻¹)⁻¹ at the last linearisation (P⁻ if nothing was learnt).
            let normal = fit.last_normal.unwrap_or(fit.information);
            if let Some(p) = normal.cholesky().map(|c| c.inverse()) {
                self.covariance = Some((active, p));
            }
        }
        Ok(ObserverReport {
            estimate: self.estimate,
            ..report
        })
    }

    /// P⁻⁻¹: the inverse of the last covariance (or the prior's, at the first report or if
    /// the components changed) plus a report's random walk `q` (current, force) and
    /// [`ObserverConfig::coefficient_process_noise`].
    fn predicted_information(&self, active: &[usize], q: [f64; 2]) -> DMatrix<f64> {
        let walk = |k: usize| match k {
            0..3 => q[0],
            3..9 => q[1],
            _ => self.observer.coefficient_process_noise * self.coefficients[k - 9].1.abs(),
        };
        let mut p = match &self.covariance {
            Some((kept, p)) if kept == active => p.clone(),
            _ => DMatrix::from_diagonal(&DVector::from_iterator(
                active.len(),
                active.iter().map(|&k| self.perturbation(k).1.powi(2)),
            )),
        };
        for (i, &k) in active.iter().enumerate() {
            p[(i, i)] += walk(k).powi(2);
        }
        let diagonal = p.diagonal();
        p.cholesky().map_or_else(
            || DMatrix::from_diagonal(&diagonal.map(|v| 1.0 / v)),
            |c| c.inverse(),
        )
    }

    /// One damped Gauss–Newton step of θ̂ about the prediction `base`; false (θ̂ unchanged)
    /// if the residual is zero or the normal equations could not be solved. `chord` keeps
    /// the first Jacobian for later steps when the observer does not re-linearise.
    fn gauss_newton_step(
        &mut self,
        window: &Window<'_>,
        base: &PredictedState,
        active: &[usize],
        chord: &mut Option<Jacobian>,
        fit: Option<&mut Fit>,
    ) -> Result<bool, PredictError> {
        let Window {
            from,
            taus,
            measured,
        } = *window;
        let r = self.weighted_residual(measured, &base.x);
        // A zero residual gives a zero step (b = Jᵀ r = 0): skip the Jacobian.
        if r.iter().all(|v| *v == 0.0) {
            return Ok(false);
        }
        let (j, lambda) = match chord.take() {
            Some(kept) => kept,
            None => self.jacobian(from, taus, base, active)?,
        };
        let jt = j.transpose();
        // Without memory the prior only damps the step; with it, it pulls θ back to the
        // estimate before the report: b = Jᵀr − P⁻⁻¹(θ̂ᵢ − θ̂⁻).
        let (a, b) = match fit {
            None => (&jt * &j + DMatrix::from_diagonal(&lambda), &jt * r),
            Some(fit) => {
                let now = DVector::from_iterator(
                    active.len(),
                    active.iter().map(|&k| self.estimate.get(k)),
                );
                let a = &jt * &j + &fit.information;
                let b = &jt * r - &fit.information * (now - &fit.anchor);
                fit.last_normal = Some(a.clone());
                (a, b)
            }
        };
        if !self.observer.relinearise {
            *chord = Some((j, lambda));
        }
        let Some(step) = a.cholesky().map(|c| c.solve(&b)) else {
            return Ok(false);
        };
        let (gain, bounds) = (self.observer.gain, self.observer.bounds);
        for (col, &k) in active.iter().enumerate() {
            let bound = match k {
                0..3 => bounds[0],
                3..9 => bounds[1],
                _ => self.observer.coefficient_bound * self.coefficients[k - 9].1.abs(),
            };
            let v = self.estimate.get(k) + gain * step[col];
            if v.is_finite() {
                self.estimate.set(k, v.clamp(-bound, bound));
            }
        }
        self.sync_model();
        Ok(true)
    }

    /// The weighted residual's finite-difference Jacobian in the `active` components of θ
    /// at θ̂ (about the prediction `base` under θ̂), and the prior's diagonal weights.
    fn jacobian(
        &self,
        from: &PredictedState,
        taus: &[Actuation],
        base: &PredictedState,
        active: &[usize],
    ) -> Result<Jacobian, PredictError> {
        let o = &self.observer;
        // The Jacobian's predictions, and the base they are differenced against, integrated
        // alike: strided, or at one RK4 step per sample, or exactly as the prediction (then
        // against `base` itself; so is a predictor already at one step per sample).
        let strided = (o.jacobian_stride > 1).then(|| self.strided(taus, o.jacobian_stride));
        let coarse = (strided.is_none()
            && o.jacobian == JacobianStep::SampleStep
            && self.steps_per_sample > 1)
            .then(|| self.coarse());
        let end = |d: &Disturbance| match (&strided, &coarse) {
            (Some(st), _) => st.predict(self, from, d),
            (None, c) => Ok(c.as_ref().unwrap_or(self).predict_with(from, taus, d)?.x),
        };
        let jac_base = match (&strided, &coarse) {
            (None, None) => base.x,
            _ => end(&self.estimate)?,
        };
        let mut j = DMatrix::zeros(12, active.len());
        let mut lambda = DVector::zeros(active.len());
        for (col, &k) in active.iter().enumerate() {
            let (h, prior) = self.perturbation(k);
            let mut d = self.estimate;
            d.set(k, d.get(k) + h);
            j.set_column(col, &(self.weighted_residual(&end(&d)?, &jac_base) / h));
            lambda[col] = 1.0 / (prior * prior);
        }
        Ok((j, lambda))
    }

    /// The finite-difference step of θ's component `k` and its prior scale (a coefficient's
    /// both relative to its nominal value).
    fn perturbation(&self, k: usize) -> (f64, f64) {
        let prior = self.observer.prior;
        match k {
            0..3 => (0.01, prior[0]),
            3..9 => (0.1, prior[1]),
            _ => {
                let nominal = self.coefficients[k - 9].1.abs();
                (0.01 * nominal, self.observer.coefficient_prior * nominal)
            }
        }
    }

    /// `taus` from `from` in strides of `stride` samples
    /// ([`ObserverConfig::jacobian_stride`]).
    fn strided(&self, taus: &[Actuation], stride: usize) -> Strided {
        let sample_s = self.sample.as_secs_f64();
        let strides = taus
            .chunks(stride)
            .filter_map(|c| c.first().map(|tau| (*tau, c.len() as f64 * sample_s)))
            .collect();
        Strided { strides }
    }

    /// What a current `current_ned` looks like to a force observer that assumes still
    /// water, at state `s` with its held actuator positions: M̂ (ν̇(x; v_c) − ν̇(x; 0)), the
    /// body force [X, Y, Z, K, M, N] that makes the still-water model's acceleration equal
    /// the model's in the current. An onboard estimate d̂ made in still water, minus this,
    /// is the force left once the current is modelled on its own
    /// ([`crate::compensated::PredictiveController::on_sensor`]).
    pub fn lumped_current_force(
        &self,
        s: &PredictedState,
        current_ned: &Vector3<f64>,
    ) -> Vector6<f64> {
        let still = self.model_acceleration(s, &Vector3::zeros());
        let moving = self.model_acceleration(s, current_ned);
        self.dynamics.mass_matrix() * (moving - still)
    }

    /// ν̇(x; v_c, d̂ = 0): the model's acceleration at `s` with its held actuator positions
    /// in the current `current_ned` and no estimated force.
    fn model_acceleration(&self, s: &PredictedState, current_ned: &Vector3<f64>) -> Vector6<f64> {
        let field = VehicleField {
            dynamics: &self.dynamics,
            actuators: &self.actuators,
            positions: s.positions,
            current_ned: *current_ned,
            extra_force: Vector6::zeros(),
        };
        field.derivative(&s.x, &Actuation::default()).varpi_dot
    }

    /// The observer's first guess of the force from one measurement of a vehicle steady on
    /// its command ([`ObserverConfig::initial_force_from_trim`]): on those axes,
    /// d̂ = −M̂ ν̇(x; v̂_c, d̂ = 0) at `s` with its held actuator positions, so that `s` is an
    /// equilibrium of the model. A no-op for no axes.
    pub fn guess_force_from_trim(&mut self, s: &PredictedState) {
        let axes = murmur_common::config::ForceAxis::mask(&self.observer.initial_force_from_trim);
        if !(self.observer.enabled && axes.contains(&true)) {
            return;
        }
        let nu_dot = self.model_acceleration(s, &self.estimate.current_ned);
        let force = -(self.dynamics.mass_matrix() * nu_dot);
        let bound = self.observer.bounds[1];
        for (k, take) in axes.iter().enumerate() {
            if *take && force[k].is_finite() {
                self.estimate.force[k] = force[k].clamp(-bound, bound);
            }
        }
    }

    /// The observer's first guess of the current from one measurement: the horizontal part
    /// of R1(ζ)[0, v, w]ᵀ (a vehicle cruising straight has almost no sideslip through the
    /// water, so its sway and heave over ground are the current's). A no-op unless
    /// configured ([`ObserverConfig::initial_current_from_sideslip`]).
    pub fn guess_current(&mut self, x: &VehicleState) {
        let o = &self.observer;
        if !(o.enabled && o.estimate_current && o.initial_current_from_sideslip) {
            return;
        }
        let side = murmur_common::math::r1(&x.zeta) * Vector3::new(0.0, x.varpi[1], x.varpi[2]);
        self.estimate.current_ned[0] = side[0].clamp(-o.bounds[0], o.bounds[0]);
        self.estimate.current_ned[1] = side[1].clamp(-o.bounds[0], o.bounds[0]);
        if o.vertical_current {
            self.estimate.current_ned[2] = side[2].clamp(-o.bounds[0], o.bounds[0]);
        }
    }

    /// W^{1/2}(a ⊖ b) over the 12 states. Unless the roll moment is estimated, the roll
    /// angle and rate are left out (weight 0): roll is unactuated and lightly damped, its
    /// residual is an oscillation the other components of θ must not be fitted to.
    fn weighted_residual(&self, a: &VehicleState, b: &VehicleState) -> DVector<f64> {
        let s = &self.observer.sigma;
        let mut r = DVector::zeros(12);
        for i in 0..3 {
            r[i] = (a.eta[i] - b.eta[i]) / s[0];
            r[3 + i] = wrap_pi(a.zeta[i] - b.zeta[i]) / s[1];
            r[6 + i] = (a.varpi[i] - b.varpi[i]) / s[2];
            r[9 + i] = (a.varpi[3 + i] - b.varpi[3 + i]) / s[3];
        }
        if !self.observer.roll_moment {
            r[3] = 0.0;
            r[9] = 0.0;
        }
        r
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use murmur_common::actuators::ActuatorConfig;
    use murmur_common::environment::CurrentConfig;
    use murmur_plant::current::CurrentModel;
    use murmur_plant::vehicle::VehicleSim;

    const TS: SimTime = SimTime::from_millis(5);
    const H: SimTime = SimTime::from_millis(1);

    fn cruising() -> VehicleState {
        VehicleState {
            eta: Vector3::new(30.0, 0.0, 10.0),
            zeta: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            varpi: Vector6::new(1.2, 0.0, 0.0, 0.0, 0.0, 0.0),
        }
    }

    /// A turning, diving command sequence, τ_k for sample k.
    fn commands(n: usize, k0: usize) -> Vec<Actuation> {
        (k0..k0 + n)
            .map(|k| {
                let t = k as f64 * 0.005;
                Actuation {
                    tau_x_n: 2.5 + 0.5 * (0.7 * t).sin(),
                    tau_m_nm: 0.8 * (0.4 * t).cos(),
                    tau_n_nm: -1.0 + 0.3 * (1.1 * t).sin(),
                }
            })
            .collect()
    }

    fn plant(params: &VehicleParams, current: CurrentConfig) -> VehicleSim {
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        VehicleSim::new(
            Dynamics::new(params).unwrap(),
            cruising(),
            H,
            act,
            CurrentModel::new(&current, 1),
        )
        .unwrap()
    }

    fn run(sim: &mut VehicleSim, taus: &[Actuation]) {
        for tau in taus {
            let t = sim.time() + TS;
            sim.advance_sample(t, tau).unwrap();
        }
    }

    fn predictor(params: &VehicleParams) -> Predictor {
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        Predictor::new(params, act, TS, H, ObserverConfig::default()).unwrap()
    }

    fn measured(sim: &VehicleSim) -> PredictedState {
        PredictedState {
            t: sim.time(),
            x: *sim.state(),
            positions: *sim.positions(),
        }
    }

    #[test]
    fn predictor_is_exact_with_a_matched_model() {
        let p = VehicleParams::prestero();
        let mut sim = plant(&p, CurrentConfig::default());
        let pred = predictor(&p);
        let start = measured(&sim);
        let taus = commands(1000, 0);
        run(&mut sim, &taus);
        let s = pred.predict(&start, &taus).unwrap();
        assert_eq!(s.t, sim.time());
        assert_eq!(s.x, *sim.state());
        assert_eq!(s.positions, *sim.positions());
        // And the same for the ideal actuators of the paper.
        let mut ideal = VehicleSim::new(
            Dynamics::new(&p).unwrap(),
            cruising(),
            H,
            ActuatorModel::Ideal,
            CurrentModel::still(),
        )
        .unwrap();
        let pi =
            Predictor::new(&p, ActuatorModel::Ideal, TS, H, ObserverConfig::default()).unwrap();
        let start = measured(&ideal);
        run(&mut ideal, &taus);
        assert_eq!(pi.predict(&start, &taus).unwrap().x, *ideal.state());
    }

    #[test]
    fn the_memo_returns_the_same_bits_as_integrating_again() {
        // A mismatched plant and a current, so θ̂ moves and the observer's Jacobian runs.
        let p = VehicleParams {
            buoyancy_n: 306.0,
            ..VehicleParams::prestero()
        };
        let current = CurrentConfig::constant(0.2, std::f64::consts::FRAC_PI_2);
        let mut sim = plant(&p, current);
        let mut with = predictor(&VehicleParams::prestero()).with_memo(true);
        let mut without = predictor(&VehicleParams::prestero());
        for m in 0..4 {
            let start = measured(&sim);
            let taus = commands(480, 480 * m);
            // The packet's prediction, then the observer's over the same commands.
            let a = with.predict(&start, &taus).unwrap();
            let b = without.predict(&start, &taus).unwrap();
            assert_eq!(a, b);
            assert!(with.memo.as_ref().is_some_and(|memo| !memo.is_empty()));
            run(&mut sim, &taus);
            let ra = with.observe(&start, &taus, sim.state()).unwrap();
            let rb = without.observe(&start, &taus, sim.state()).unwrap();
            assert_eq!(ra, rb);
            assert_eq!(with.estimate(), without.estimate());
        }
        assert_ne!(*with.estimate(), Disturbance::default());
    }

    #[test]
    fn a_matched_model_leaves_the_estimate_at_zero() {
        let p = VehicleParams::prestero();
        let mut sim = plant(&p, CurrentConfig::default());
        let mut pred = predictor(&p);
        let start = measured(&sim);
        let taus = commands(480, 0);
        run(&mut sim, &taus);
        let rep = pred.observe(&start, &taus, sim.state()).unwrap();
        assert_eq!(rep.position_residual_m, 0.0);
        assert_eq!(*pred.estimate(), Disturbance::default());
    }

    /// Position residuals of predicting 2.4 s intervals, one per observer update, with and
    /// without the observer, and the final estimate.
    fn residuals(
        params_plant: &VehicleParams,
        current: CurrentConfig,
        updates: usize,
        straight: bool,
    ) -> (Vec<f64>, Vec<f64>, Disturbance) {
        let mut sim = plant(params_plant, current);
        let mut pred = predictor(&VehicleParams::prestero());
        let mut blind = Predictor::new(
            &VehicleParams::prestero(),
            ActuatorModel::new(&ActuatorConfig::remus100()).unwrap(),
            TS,
            H,
            ObserverConfig {
                enabled: false,
                ..ObserverConfig::default()
            },
        )
        .unwrap();
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for m in 0..updates {
            let start = measured(&sim);
            let mut taus = commands(480, 480 * m);
            if straight {
                taus.iter_mut().for_each(|t| {
                    *t = Actuation {
                        tau_x_n: 3.0,
                        ..Actuation::default()
                    }
                });
            }
            run(&mut sim, &taus);
            with.push(
                pred.observe(&start, &taus, sim.state())
                    .unwrap()
                    .position_residual_m,
            );
            without.push(
                blind
                    .observe(&start, &taus, sim.state())
                    .unwrap()
                    .position_residual_m,
            );
        }
        (with, without, *pred.estimate())
    }

    #[test]
    fn the_observer_learns_a_current() {
        // A 0.2 m/s current to the east on a turning vehicle: the measured velocity already
        // holds the current, so the residual is what turning in it does (~8 cm in 2.4 s).
        let (with, without, est) = residuals(
            &VehicleParams::prestero(),
            CurrentConfig::constant(0.2, std::f64::consts::FRAC_PI_2),
            8,
            false,
        );
        let (first, last) = (with[0], with[7]);
        assert!(first > 0.05, "first residual {first}");
        assert!(without[7] > 0.05, "{without:?}");
        assert!(last < 0.01 * first, "residual {first} → {last}");
        assert!((est.current_ned[1] - 0.2).abs() < 0.005, "{est:?}");
        assert!(est.current_ned[0].abs() < 0.005, "{est:?}");
    }

    /// Eight reports of 480 samples of a turning vehicle in a 0.2 m/s current to the
    /// east, observed by `pred`: its last position residual and its estimate.
    fn learn_current(mut pred: Predictor) -> (f64, Disturbance) {
        let current = CurrentConfig::constant(0.2, std::f64::consts::FRAC_PI_2);
        let mut sim = plant(&VehicleParams::prestero(), current);
        let mut last = 0.0;
        for m in 0..8 {
            let start = measured(&sim);
            let taus = commands(480, 480 * m);
            run(&mut sim, &taus);
            last = pred
                .observe(&start, &taus, sim.state())
                .unwrap()
                .position_residual_m;
        }
        (last, *pred.estimate())
    }

    fn observing(observer: ObserverConfig, step: SimTime) -> Predictor {
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        Predictor::new(&VehicleParams::prestero(), act, TS, step, observer).unwrap()
    }

    #[test]
    fn a_model_at_one_rk4_step_per_sample_predicts_the_plant_to_a_micrometre() {
        // The plant steps 1 ms, the model 5 ms: RK4's error over 5 s of manoeuvring.
        let p = VehicleParams::prestero();
        let mut sim = plant(&p, CurrentConfig::constant(0.2, 1.0));
        let mut pred = observing(ObserverConfig::default(), TS);
        pred.set_estimate(Disturbance {
            current_ned: Vector3::new(0.2 * 1.0_f64.cos(), 0.2 * 1.0_f64.sin(), 0.0),
            ..Disturbance::default()
        });
        let start = measured(&sim);
        let taus = commands(1000, 0);
        run(&mut sim, &taus);
        let s = pred.predict(&start, &taus).unwrap();
        let err = (s.x.eta - sim.state().eta).norm();
        assert!(err > 0.0 && err < 1e-6, "position error {err} m");
        assert!((s.x.varpi - sim.state().varpi).norm() < 1e-6);
    }

    #[test]
    fn strided_and_chord_jacobians_learn_the_same_current() {
        let exact = learn_current(predictor(&VehicleParams::prestero()));
        let cases = [
            (
                "stride 10",
                ObserverConfig {
                    jacobian_stride: 10,
                    ..ObserverConfig::default()
                },
            ),
            (
                "chord",
                ObserverConfig {
                    relinearise: false,
                    ..ObserverConfig::default()
                },
            ),
            (
                "stride 10, chord",
                ObserverConfig {
                    jacobian_stride: 10,
                    relinearise: false,
                    ..ObserverConfig::default()
                },
            ),
        ];
        for (name, observer) in cases {
            let (last, est) = learn_current(observing(observer, H));
            assert!((est.current_ned[1] - 0.2).abs() < 0.005, "{name}: {est:?}");
            assert!(
                (est.current_ned - exact.1.current_ned).norm() < 0.002,
                "{name}: {est:?} vs {:?}",
                exact.1
            );
            assert!(last < 0.01, "{name}: residual {last}");
            // Not the exact Jacobian's bits: the option changed the computation.
            assert_ne!(est, exact.1, "{name}");
        }
    }

    #[test]
    fn a_sample_step_jacobian_learns_the_same_current_and_a_zero_residual_changes_nothing() {
        let current = CurrentConfig::constant(0.2, std::f64::consts::FRAC_PI_2);
        let observer = ObserverConfig {
            jacobian: JacobianStep::SampleStep,
            ..ObserverConfig::default()
        };
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let mut coarse =
            Predictor::new(&VehicleParams::prestero(), act, TS, H, observer.clone()).unwrap();
        let mut exact = predictor(&VehicleParams::prestero());
        let mut sim = plant(&VehicleParams::prestero(), current);
        let mut last = (0.0, 0.0);
        for m in 0..8 {
            let start = measured(&sim);
            let taus = commands(480, 480 * m);
            run(&mut sim, &taus);
            let c = coarse.observe(&start, &taus, sim.state()).unwrap();
            let e = exact.observe(&start, &taus, sim.state()).unwrap();
            last = (c.position_residual_m, e.position_residual_m);
        }
        let (c, e) = (coarse.estimate(), exact.estimate());
        assert!((c.current_ned[1] - 0.2).abs() < 0.005, "{c:?}");
        assert!(
            (c.current_ned - e.current_ned).norm() < 0.002,
            "{c:?} vs {e:?}"
        );
        assert!(last.0 < 0.01 && last.1 < 0.01, "{last:?}");
        // A measurement equal to the prediction leaves θ̂ exactly where it was.
        let start = measured(&sim);
        let taus = commands(480, 0);
        let predicted = coarse.predict(&start, &taus).unwrap();
        let before = *coarse.estimate();
        let r = coarse.observe(&start, &taus, &predicted.x).unwrap();
        assert_eq!(r.position_residual_m, 0.0);
        assert_eq!(*coarse.estimate(), before);
    }

    #[test]
    fn the_observer_corrects_a_buoyancy_mismatch() {
        // B = 306 N against the model's 299: 7 N up, ≈ −7 N on body Z while level.
        let p = VehicleParams {
            buoyancy_n: 306.0,
            ..VehicleParams::prestero()
        };
        // The vehicle slows, pitches and rolls (propeller torque), so a constant force is
        // only an approximation: the observer must still cut the residual.
        let (with, without, est) = residuals(&p, CurrentConfig::default(), 10, true);
        let tail = |v: &[f64]| v[4..].iter().sum::<f64>();
        assert!(
            tail(&with) < 0.5 * tail(&without),
            "{with:?} vs {without:?}"
        );
        assert!(est.force[2] < -3.0 && est.force[2] > -10.0, "{est:?}");
    }

    /// The sway drag of `prestero-alternative`'s direction (Y_v|v| = −425.75, λ = 0.75)
    /// against the model's −1310, learnt over `reports` reports of 2.4 s of turning.
    fn learn_sway_drag(observer: ObserverConfig, reports: usize) -> (Predictor, Vec<f64>) {
        let truth = VehicleParams {
            y_vv: -425.75,
            ..VehicleParams::prestero()
        };
        let mut sim = plant(&truth, CurrentConfig::default());
        // The model at one RK4 step per sample, as the acoustic scenarios run it.
        let mut pred = observing(observer, TS);
        let mut residuals = Vec::new();
        for m in 0..reports {
            let start = measured(&sim);
            let taus = commands(480, 480 * m);
            run(&mut sim, &taus);
            let r = pred.observe(&start, &taus, sim.state()).unwrap();
            residuals.push(r.position_residual_m);
        }
        (pred, residuals)
    }

    fn sway_drag_observer() -> ObserverConfig {
        ObserverConfig {
            coefficients: vec!["y_vv".into()],
            process_noise: Some([0.02, 0.3]),
            jacobian_stride: 10,
            ..ObserverConfig::default()
        }
    }

    #[test]
    fn the_observer_learns_a_sway_drag_and_the_model_follows_its_estimate() {
        let (pred, residuals) = learn_sway_drag(sway_drag_observer(), 12);
        let estimates = pred.coefficient_estimates();
        let [(name, nominal, delta)] = &estimates[..] else {
            panic!("one coefficient: {estimates:?}");
        };
        let (nominal, delta) = (*nominal, *delta);
        assert_eq!((name.as_str(), nominal), ("y_vv", -1310.0));
        // More than half way from −1310 to −425.75 (−867.9), and not past the truth by much.
        let y_vv = nominal + delta;
        assert!(y_vv > -867.9 && y_vv < -300.0, "{y_vv}");
        let tail = residuals[8..].iter().sum::<f64>() / 4.0;
        assert_eq!(pred.dynamics.params().y_vv, y_vv);
        // Without the coefficient the same force-and-current observer is left further off.
        let (plain, plain_residuals) = learn_sway_drag(
            ObserverConfig {
                coefficients: Vec::new(),
                ..sway_drag_observer()
            },
            12,
        );
        assert!(plain.coefficient_estimates().is_empty());
        let plain_tail = plain_residuals[8..].iter().sum::<f64>() / 4.0;
        assert!(tail < plain_tail, "{tail} vs {plain_tail}");
    }

    #[test]
    fn a_coefficient_estimate_is_bounded_and_names_are_checked() {
        let bound = ObserverConfig {
            coefficient_bound: 0.1,
            ..sway_drag_observer()
        };
        let (pred, _) = learn_sway_drag(bound, 6);
        let (_, nominal, delta) = pred.coefficient_estimates()[0].clone();
        assert!(delta.abs() <= 0.1 * nominal.abs() + 1e-9, "{delta}");
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let p = VehicleParams::prestero();
        for names in [vec!["nope"], vec!["x_g"], vec!["y_vv", "y_vv"]] {
            let o = ObserverConfig {
                coefficients: names.iter().map(|n| n.to_string()).collect(),
                ..ObserverConfig::default()
            };
            let err = Predictor::new(&p, act, TS, H, o).unwrap_err();
            assert!(
                matches!(err, PredictError::Coefficient(_)),
                "{names:?}: {err}"
            );
        }
    }

    #[test]
    fn a_random_walk_observer_remembers_and_its_covariance_shrinks() {
        // A constant current: with memory the estimate is as good as without, and the
        // covariance of the current after eight reports is below its prior.
        let kalman = ObserverConfig {
            process_noise: Some([0.02, 0.3]),
            ..ObserverConfig::default()
        };
        let (_, est) = learn_current(observing(kalman.clone(), H));
        assert!((est.current_ned[1] - 0.2).abs() < 0.01, "{est:?}");
        assert!(est.current_ned[0].abs() < 0.01, "{est:?}");
        let mut pred = observing(kalman, H);
        let mut sim = plant(
            &VehicleParams::prestero(),
            CurrentConfig::constant(0.2, std::f64::consts::FRAC_PI_2),
        );
        let mut variances = Vec::new();
        for m in 0..6 {
            let start = measured(&sim);
            let taus = commands(480, 480 * m);
            run(&mut sim, &taus);
            pred.observe(&start, &taus, sim.state()).unwrap();
            let (active, p) = pred.covariance.clone().unwrap();
            assert_eq!(active, vec![0, 1, 3, 4, 5, 7, 8]);
            variances.push(p[(1, 1)]);
        }
        let prior = pred.observer.prior[0].powi(2);
        assert!(variances[5] < 0.05 * prior, "{variances:?}");
        assert!(variances[5] <= variances[0], "{variances:?}");
    }

    #[test]
    fn the_first_force_from_a_trim_makes_the_reported_state_an_equilibrium() {
        // A vehicle held level by a pitch moment against an unknown one: the model, with
        // d̂ from the trim on Z and M, has no heave or pitch acceleration there.
        let o = ObserverConfig {
            initial_force_from_trim: vec![
                murmur_common::config::ForceAxis::Z,
                murmur_common::config::ForceAxis::M,
            ],
            ..ObserverConfig::default()
        };
        let mut pred = observing(o, H);
        let mut s = PredictedState {
            t: SimTime::ZERO,
            x: cruising(),
            positions: ActuatorState::default(),
        };
        s.x.zeta[1] = 0.1;
        s.x.varpi[2] = 0.05;
        let before = pred.lumped_current_force(&s, &Vector3::zeros());
        assert_eq!(before, Vector6::zeros());
        pred.guess_force_from_trim(&s);
        let d = pred.estimate().force;
        assert!(d[2] != 0.0 && d[4] != 0.0, "{d}");
        assert_eq!([d[0], d[1], d[3], d[5]], [0.0; 4]);
        let field = VehicleField {
            dynamics: &pred.dynamics,
            actuators: &pred.actuators,
            positions: s.positions,
            current_ned: Vector3::zeros(),
            extra_force: d,
        };
        let nu_dot = field.derivative(&s.x, &Actuation::default()).varpi_dot;
        // Z and M balanced; the coupled mass matrix leaves the others near, not at, zero.
        let f = pred.dynamics.mass_matrix() * nu_dot;
        assert!(f[2].abs() < 1e-9 && f[4].abs() < 1e-9, "{f}");
        // Without axes it does nothing.
        let mut none = observing(ObserverConfig::default(), H);
        none.guess_force_from_trim(&s);
        assert_eq!(none.estimate().force, Vector6::zeros());
    }
}
