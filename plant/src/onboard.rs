//! The vehicle's onboard disturbance observer (`[sensor.estimator] kind = "force"`): what
//! the vehicle can learn about the model error from its own 200 Hz data, sent in every
//! report so that the controller's predictor starts each prediction from an estimate that is
//! seconds fresher than one it could fit from one report per TDMA cycle.
//!
//! **What it uses**: the measured state at both ends of each sample, the actuator positions
//! the vehicle held over it (fin angles and propeller speed, from its own actuators), and
//! the *nominal* model, the parameters and actuator model of `[controller.model]`. Never the
//! plant's true parameters and never the true current.
//!
//! **Per sample** [t_k, t_k + T_s) ([`ForceObserver::update`]):
//! 1. predict the sample with the nominal model in still water plus the estimate d̂_k,
//!    integrated exactly as the plant integrates (RK4 at the plant step, the held positions):
//!    ν̂_{k+1} = Φ_{T_s}(x_k; d̂_k);
//! 2. the velocity residual e_k = ν_{k+1} − ν̂_{k+1}: to first order in T_s,
//!    e_k = T_s M̂⁻¹ (d − d̂_k), so M̂ e_k / T_s is the force the estimate misses;
//! 3. d̂_{k+1} = d̂_k + (T_s / T_f) · M̂ e_k / T_s = d̂_k + M̂ e_k / T_f, a first-order
//!    filter of the lumped force with time constant T_f (a discrete disturbance observer,
//!    Chen 2000, on the generalised momentum of (2)); axes not estimated stay 0.
//!
//! d̂ lumps everything the nominal model misses in the body frame: buoyancy and trim, drag
//! and lift error, and the current's effect on them (the current is not separated from a
//! force: over ground the vehicle's kinematics η̇ = R1 ν hold whatever the water does).
//! With the nominal model equal to the plant in still water the residual is exactly zero, so
//! d̂ stays exactly 0 and the controller's prediction stays exact to the bit.
//!
//! **With a water track** (`[sensor.estimator.water_track]`, [`CurrentMeter`]) the vehicle
//! measures the current itself, and step 1 predicts the sample in that measured current
//! v̂_c instead of still water: d̂ then holds the model error alone, and the report carries
//! v̂_c beside it. The meter's measurement is the true current plus a bias drawn once and
//! white noise per sample (what a DVL water track gives), averaged with time constant T_c:
//! ĉ_{k+1} = ĉ_k + (T_s / T_c)(v_c + b + n_k − ĉ_k), ĉ_0 = v_c + b + n_0, in the horizontal
//! plane (the down component of ĉ is 0).
//!
//! ```
//! use murmur_common::actuators::ActuatorConfig;
//! use murmur_common::params::VehicleParams;
//! use murmur_common::{Actuation, SimTime, VehicleState};
//! use murmur_plant::{actuators::ActuatorModel, current::CurrentModel, vehicle::VehicleSim, Dynamics};
//! use murmur_plant::onboard::ForceObserver;
//!
//! // The plant is 7 N buoyant; the vehicle's software believes Prestero's neutral 299 N.
//! let nominal = VehicleParams::prestero();
//! let mut plant_params = nominal.clone();
//! plant_params.buoyancy_n = 306.0;
//! let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
//! let (ts, h) = (SimTime::from_millis(5), SimTime::from_millis(1));
//! let mut x0 = VehicleState::rest();
//! x0.varpi[0] = 1.2;
//! let mut plant =
//!     VehicleSim::new(Dynamics::new(&plant_params).unwrap(), x0, h, act, CurrentModel::still()).unwrap();
//! let heave_and_pitch = [false, false, true, false, true, false];
//! let mut obs = ForceObserver::new(&nominal, act, ts, h, 0.5, heave_and_pitch).unwrap();
//! let tau = Actuation { tau_x_n: 2.3, tau_m_nm: 0.0, tau_n_nm: 0.0 };
//! for k in 0..400 {
//!     let before = *plant.state();
//!     plant.advance_sample(SimTime::from_millis(5 * (k + 1)), &tau).unwrap();
//!     obs.update(&before, plant.positions(), plant.state());
//! }
//! // Two seconds (4 T_f) later d̂ has found the 7 N of heave force (Z is down, so −7 N).
//! assert!((obs.estimate()[2] + 7.0).abs() < 0.5, "{}", obs.estimate()[2]);
//! ```

use crate::actuators::{ActuatorModel, ActuatorState};
use crate::current::standard_normal;
use crate::dynamics::Dynamics;
use crate::error::PlantError;
use crate::integrator::{rk4_steps, steps_per_sample};
use crate::vehicle::VehicleField;
use murmur_common::params::VehicleParams;
use murmur_common::state::VehicleState;
use murmur_common::time::SimTime;
use nalgebra::{Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The vehicle's measurement of the current (module docs, "With a water track").
#[derive(Debug, Clone)]
pub struct CurrentMeter {
    bias: Vector3<f64>,
    noise_m_s: f64,
    /// T_s / T_c.
    gain: f64,
    rng: ChaCha8Rng,
    estimate: Option<Vector3<f64>>,
}

impl CurrentMeter {
    /// A meter with white noise σ `noise_m_s` per sample and per axis, a bias drawn now with
    /// σ `bias_m_s` per axis, averaged over `time_constant_s` at samples of `sample_s`, its
    /// draws from `seed`.
    ///
    /// # Errors
    /// [`PlantError::Estimator`] for a negative or non-finite σ, or a time constant below
    /// the sample.
    pub fn new(
        noise_m_s: f64,
        bias_m_s: f64,
        time_constant_s: f64,
        sample_s: f64,
        seed: u64,
    ) -> Result<Self, PlantError> {
        let bad = |what: &str, v: f64| PlantError::Estimator {
            message: format!("water_track.{what} must be finite and ≥ 0, got {v}"),
        };
        if !(noise_m_s.is_finite() && noise_m_s >= 0.0) {
            return Err(bad("noise_m_s", noise_m_s));
        }
        if !(bias_m_s.is_finite() && bias_m_s >= 0.0) {
            return Err(bad("bias_m_s", bias_m_s));
        }
        if !(time_constant_s.is_finite() && time_constant_s >= sample_s && sample_s > 0.0) {
            return Err(PlantError::Estimator {
                message: format!(
                    "water_track.time_constant_s must be ≥ the sample {sample_s} s, got {time_constant_s}"
                ),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bias = horizontal_normal(&mut rng, bias_m_s);
        Ok(Self {
            bias,
            noise_m_s,
            gain: sample_s / time_constant_s,
            rng,
            estimate: None,
        })
    }

    /// One measurement of the water `current_ned` (the truth, which only this meter sees),
    /// folded into the average; returns the average ĉ. Only the horizontal current is
    /// measured: ĉ's down component is 0 (an ocean current is horizontal, and a vehicle that
    /// took its water track's vertical bias for a current would climb or sink on it).
    pub fn measure(&mut self, current_ned: &Vector3<f64>) -> Vector3<f64> {
        let n = horizontal_normal(&mut self.rng, self.noise_m_s);
        let m = Vector3::new(current_ned[0], current_ned[1], 0.0) + self.bias + n;
        let c = match self.estimate {
            None => m,
            Some(c) => c + (m - c) * self.gain,
        };
        self.estimate = Some(c);
        c
    }

    /// ĉ, the averaged measurement (0 before the first).
    pub fn estimate(&self) -> Vector3<f64> {
        self.estimate.unwrap_or_else(Vector3::zeros)
    }
}

/// σ times a N(0, 1) draw north and east (two draws), 0 down.
fn horizontal_normal(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    let north = sigma * standard_normal(rng);
    Vector3::new(north, sigma * standard_normal(rng), 0.0)
}

/// The onboard force observer (module docs).
#[derive(Debug, Clone)]
pub struct ForceObserver {
    dynamics: Dynamics,
    actuators: ActuatorModel,
    step_s: f64,
    steps_per_sample: u64,
    /// 1 / T_f, 1/s.
    inv_time_constant: f64,
    /// 1 for the axes estimated, 0 for the others.
    mask: Vector6<f64>,
    estimate: Vector6<f64>,
    /// The water track, if the vehicle measures the current.
    meter: Option<CurrentMeter>,
}

impl ForceObserver {
    /// An observer on the nominal `params` and `actuators`, for samples `sample` integrated
    /// at `step` (the plant's), with time constant `time_constant_s`, estimating the
    /// components `axes` of [X, Y, Z, K, M, N].
    ///
    /// # Errors
    /// [`PlantError`] for bad parameters, or a sample that is not a positive multiple of the
    /// step, or a time constant that is not positive.
    pub fn new(
        params: &VehicleParams,
        actuators: ActuatorModel,
        sample: SimTime,
        step: SimTime,
        time_constant_s: f64,
        axes: [bool; 6],
    ) -> Result<Self, PlantError> {
        let Some(steps_per_sample) = steps_per_sample(sample, step) else {
            return Err(PlantError::Estimator {
                message: format!(
                    "the sample time {sample} must be a positive multiple of the step {step}"
                ),
            });
        };
        if !(time_constant_s.is_finite() && time_constant_s > 0.0) {
            return Err(PlantError::Estimator {
                message: format!("time_constant_s must be > 0, got {time_constant_s}"),
            });
        }
        let dynamics = Dynamics::new(params)?;
        let mask = Vector6::from_fn(|k, _| if axes[k] { 1.0 } else { 0.0 });
        Ok(Self {
            dynamics,
            actuators,
            step_s: step.as_secs_f64(),
            steps_per_sample,
            inv_time_constant: 1.0 / time_constant_s,
            mask,
            estimate: Vector6::zeros(),
            meter: None,
        })
    }

    /// With a water track: d̂ is estimated in the current the meter measures, and
    /// [`Self::current`] reports it.
    pub fn with_current_meter(mut self, meter: CurrentMeter) -> Self {
        self.meter = Some(meter);
        self
    }

    /// ĉ, the measured current, NED, m/s (`None` without a water track).
    pub fn current(&self) -> Option<Vector3<f64>> {
        self.meter.as_ref().map(CurrentMeter::estimate)
    }

    /// d̂ = [X, Y, Z, K, M, N] in body axes, N and N m.
    pub fn estimate(&self) -> &Vector6<f64> {
        &self.estimate
    }

    /// The water track's measurement of the water `current_ned` at a sample instant (the
    /// truth, which only the meter sees, through its noise and bias): call it at each sample
    /// before the report of that sample is built. A no-op without a water track.
    pub fn measure_current(&mut self, current_ned: &Vector3<f64>) {
        if let Some(m) = &mut self.meter {
            m.measure(current_ned);
        }
    }

    /// Steps 1–3 of the module docs for the sample from `before` to `after`, over which the
    /// vehicle held `positions`, predicted in the water track's current (still water
    /// without one). A non-finite residual (a diverging vehicle) leaves d̂ as it was.
    pub fn update(
        &mut self,
        before: &VehicleState,
        positions: &ActuatorState,
        after: &VehicleState,
    ) {
        let water = self.current().unwrap_or_else(Vector3::zeros);
        let field = VehicleField {
            dynamics: &self.dynamics,
            actuators: &self.actuators,
            positions: *positions,
            current_ned: water,
            extra_force: self.estimate,
        };
        let x = rk4_steps(&field, before, self.step_s, self.steps_per_sample);
        let e = after.varpi - x.varpi;
        // An exact prediction moves nothing: keeps a matched model's d̂ at exactly 0.
        if e == Vector6::zeros() {
            return;
        }
        let step =
            (self.dynamics.mass_matrix() * e * self.inv_time_constant).component_mul(&self.mask);
        if step.iter().all(|v| v.is_finite()) {
            self.estimate += step;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::current::CurrentModel;
    use crate::vehicle::VehicleSim;
    use murmur_common::actuators::ActuatorConfig;
    use murmur_common::state::Actuation;

    const ALL_BUT_ROLL: [bool; 6] = [true, true, true, false, true, true];

    fn run(
        plant_params: &VehicleParams,
        current: CurrentModel,
        samples: u64,
    ) -> (ForceObserver, VehicleSim) {
        run_with(plant_params, current, samples, None)
    }

    fn run_with(
        plant_params: &VehicleParams,
        current: CurrentModel,
        samples: u64,
        meter: Option<CurrentMeter>,
    ) -> (ForceObserver, VehicleSim) {
        let nominal = VehicleParams::prestero();
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let (ts, h) = (SimTime::from_millis(5), SimTime::from_millis(1));
        let mut x0 = VehicleState::rest();
        x0.varpi[0] = 1.2;
        let mut plant =
            VehicleSim::new(Dynamics::new(plant_params).unwrap(), x0, h, act, current).unwrap();
        let mut obs = ForceObserver::new(&nominal, act, ts, h, 0.5, ALL_BUT_ROLL).unwrap();
        if let Some(m) = meter {
            obs = obs.with_current_meter(m);
        }
        let tau = Actuation {
            tau_x_n: 2.3,
            tau_m_nm: 0.2,
            tau_n_nm: -0.3,
        };
        for k in 0..samples {
            let before = *plant.state();
            obs.measure_current(&plant.current_ned());
            plant
                .advance_sample(SimTime::from_millis(5 * (k + 1)), &tau)
                .unwrap();
            obs.update(&before, plant.positions(), plant.state());
        }
        (obs, plant)
    }

    #[test]
    fn a_matched_model_in_still_water_estimates_exactly_zero() {
        let (obs, _) = run(&VehicleParams::prestero(), CurrentModel::still(), 600);
        assert_eq!(*obs.estimate(), Vector6::zeros());
    }

    #[test]
    fn a_buoyancy_error_is_found_in_heave_and_the_estimate_predicts_the_next_sample() {
        let mut p = VehicleParams::prestero();
        p.buoyancy_n = 306.0;
        let (mut obs, mut plant) = run(&p, CurrentModel::still(), 1000);
        // W − B = −7 N acts along body z (down) at small pitch: d̂_Z ≈ −7 cos θ.
        let theta = plant.state().zeta[1];
        assert!(
            (obs.estimate()[2] + 7.0 * theta.cos()).abs() < 0.5,
            "d̂ = {:?}",
            obs.estimate()
        );
        assert_eq!(obs.estimate()[3], 0.0, "roll moment not estimated");
        // With d̂, the nominal model predicts the next sample's velocity far better than
        // without it.
        let before = *plant.state();
        let tau = Actuation {
            tau_x_n: 2.3,
            tau_m_nm: 0.2,
            tau_n_nm: -0.3,
        };
        plant
            .advance_sample(SimTime::from_millis(5 * 1001), &tau)
            .unwrap();
        let pos = *plant.positions();
        let predict = |d: Vector6<f64>| {
            let field = VehicleField {
                dynamics: &obs.dynamics,
                actuators: &obs.actuators,
                positions: pos,
                current_ned: Vector3::zeros(),
                extra_force: d,
            };
            let x = rk4_steps(&field, &before, 0.001, 5);
            (plant.state().varpi - x.varpi).norm()
        };
        let with = predict(*obs.estimate());
        let without = predict(Vector6::zeros());
        assert!(with < 0.2 * without, "with d̂ {with}, without {without}");
        obs.update(&before, &pos, plant.state());
    }

    #[test]
    fn a_current_shows_as_a_lumped_force() {
        let cfg = murmur_common::environment::CurrentConfig {
            velocity_ned_m_s: [0.0, 0.2, 0.0],
            gauss_markov: None,
        };
        let current = CurrentModel::new(&cfg, 0);
        let (obs, _) = run(&VehicleParams::prestero(), current, 400);
        assert!(obs.estimate().norm() > 1.0, "d̂ = {:?}", obs.estimate());
        assert!(obs.estimate().iter().all(|v| v.is_finite()));
    }

    fn east_current() -> CurrentModel {
        let cfg = murmur_common::environment::CurrentConfig {
            velocity_ned_m_s: [0.0, 0.2, 0.0],
            gauss_markov: None,
        };
        CurrentModel::new(&cfg, 0)
    }

    #[test]
    fn an_exact_water_track_takes_the_current_out_of_the_estimate() {
        // The same current as above, measured without noise or bias: what is left of d̂
        // is the plant's 1 ms integration against the observer's, not the current.
        let meter = CurrentMeter::new(0.0, 0.0, 1.0, 0.005, 7).unwrap();
        let (obs, _) = run_with(&VehicleParams::prestero(), east_current(), 400, Some(meter));
        let (lumped, _) = run(&VehicleParams::prestero(), east_current(), 400);
        assert_eq!(obs.current(), Some(Vector3::new(0.0, 0.2, 0.0)));
        assert!(obs.estimate().norm() < 1e-6, "d̂ = {:?}", obs.estimate());
        assert!(
            lumped.estimate().norm() > 1.0,
            "d̂ = {:?}",
            lumped.estimate()
        );
    }

    #[test]
    fn a_noisy_water_track_averages_to_the_current_plus_its_bias_and_is_seeded() {
        let truth = Vector3::new(0.2, -0.1, 0.0);
        let measure = |seed| {
            let mut m = CurrentMeter::new(0.05, 0.01, 5.0, 0.005, seed).unwrap();
            assert_eq!(m.estimate(), Vector3::zeros(), "nothing measured yet");
            // 60 s: twelve time constants.
            for _ in 0..12_000 {
                m.measure(&truth);
            }
            (m.estimate(), m.bias)
        };
        let (c, bias) = measure(3);
        assert_eq!((c[2], bias[2]), (0.0, 0.0), "the horizontal current only");
        // σ of the average: 0.05 √(T_s / 2T_c) ≈ 1.1 mm/s per axis; 5σ.
        assert!(
            (c - truth - bias).amax() < 0.0056,
            "ĉ − v_c − b = {:?}",
            c - truth - bias
        );
        assert!(bias.amax() > 0.0 && bias.amax() < 0.05, "bias {bias:?}");
        assert_eq!(measure(3), (c, bias), "the same seed gives the same draws");
        assert_ne!(measure(4).1, bias, "another seed another bias");
    }

    #[test]
    fn bad_water_tracks_are_refused() {
        assert!(CurrentMeter::new(-0.1, 0.0, 1.0, 0.005, 0).is_err());
        assert!(CurrentMeter::new(0.0, f64::NAN, 1.0, 0.005, 0).is_err());
        assert!(CurrentMeter::new(0.0, 0.0, 0.001, 0.005, 0).is_err());
    }

    #[test]
    fn bad_settings_are_refused() {
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let p = VehicleParams::prestero();
        let (ts, h) = (SimTime::from_millis(5), SimTime::from_millis(1));
        assert!(ForceObserver::new(&p, act, ts, h, 0.0, ALL_BUT_ROLL).is_err());
        assert!(ForceObserver::new(&p, act, ts, h, f64::NAN, ALL_BUT_ROLL).is_err());
        assert!(ForceObserver::new(
            &p,
            act,
            ts,
            SimTime::from_nanos(1_500_000),
            1.0,
            ALL_BUT_ROLL
        )
        .is_err());
    }
}
