//! The vehicle's trim phase (`[initial.trim]`): the onboard autopilot that flies the vehicle
//! straight and level before the mission's t = 0, and the trim command it leaves behind.
//!
//! Real AUV missions start with one: after the dive the vehicle holds depth, heading and
//! speed while its navigation and trim settle. Here it lets the onboard estimate
//! (`crate::onboard`) converge and the fins find the moment the water asks for (a buoyant
//! vehicle needs stern plane to fly level), so that the controller's first packets are
//! planned from a settled vehicle instead of one that has flown 2 s on fins at zero.
//!
//! **The autopilot** ([`Autopilot::command`]), per sample, from the measured state only
//! (nothing of the plant's parameters or the current), with integrals clamped against
//! wind-up:
//! - surge: τX = τX₀ + k_u (u* − u) + k_ui ∫(u* − u) dt, τX₀ the nominal trim thrust;
//! - depth through pitch: θ* = clamp(k_z (z − z*) + k_zi ∫(z − z*) dt, ±θ_max) (z down: too
//!   deep asks for nose up), then τM = k_θ (θ* − θ) − k_q q + k_θi ∫(θ* − θ) dt;
//! - heading: τN = k_ψ ⟨ψ* − ψ⟩ − k_r r + k_ψi ∫⟨ψ* − ψ⟩ dt (⟨·⟩ wrapped to (−π, π]).
//!
//! **The trim command** is the mean of the autopilot's commands over the trim's last
//! `average_s` ([`Autopilot::trim_command`]): what the vehicle plays until the first packet
//! does, and sends in each report so that the controller's mirror of its playback knows it.

use murmur_common::config::TrimConfig;
use murmur_common::math::wrap_pi;
use murmur_common::state::{Actuation, VehicleState};
use nalgebra::Vector3;

/// Bound on each integral's contribution, in the units of its output (N, N m, rad).
const INTEGRAL_LIMIT: [f64; 4] = [4.0, 0.2, 3.0, 3.0];

/// The onboard autopilot of the trim phase (module docs).
#[derive(Debug, Clone)]
pub struct Autopilot {
    cfg: TrimConfig,
    /// u*, z*, ψ*.
    speed_m_s: f64,
    depth_m: f64,
    heading_rad: f64,
    thrust_n: f64,
    sample_s: f64,
    /// ∫ of the speed, depth, pitch and heading errors.
    integral: [f64; 4],
    /// The sum of the commands [τX, τM, τN] in the averaging window so far.
    sum: Vector3<f64>,
    /// Samples before the averaging window starts, in the whole trim, and taken so far.
    window_start: u64,
    samples: u64,
    taken: u64,
}

impl Autopilot {
    /// An autopilot holding `target`'s surge speed, depth and heading, with the nominal trim
    /// thrust `thrust_n`, on samples of `sample_s`.
    pub fn new(cfg: &TrimConfig, target: &VehicleState, thrust_n: f64, sample_s: f64) -> Self {
        let samples = (cfg.duration_s / sample_s).round().max(1.0) as u64;
        let window = ((cfg.average_s / sample_s).round() as u64).clamp(1, samples);
        Self {
            cfg: cfg.clone(),
            speed_m_s: target.varpi[0],
            depth_m: target.eta[2],
            heading_rad: target.zeta[2],
            thrust_n,
            sample_s,
            integral: [0.0; 4],
            sum: Vector3::zeros(),
            window_start: samples - window,
            samples,
            taken: 0,
        }
    }

    /// Samples in the trim phase.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The command for the next sample from the measured state `x` (module docs), counted
    /// into the trim command once in the averaging window.
    pub fn command(&mut self, x: &VehicleState) -> Actuation {
        let c = &self.cfg;
        let dt = self.sample_s;
        let e_u = self.speed_m_s - x.varpi[0];
        let e_z = x.eta[2] - self.depth_m;
        let theta_max = c.max_pitch_deg.to_radians();
        let integrate = |i: &mut f64, e: f64, k_i: f64, limit: f64| {
            if k_i > 0.0 {
                *i = (*i + e * dt).clamp(-limit / k_i, limit / k_i);
            }
            k_i * *i
        };
        let i_u = integrate(
            &mut self.integral[0],
            e_u,
            c.speed_gains[1],
            INTEGRAL_LIMIT[0],
        );
        let i_z = integrate(
            &mut self.integral[1],
            e_z,
            c.depth_gains[1],
            INTEGRAL_LIMIT[1],
        );
        let theta_ref = (c.depth_gains[0] * e_z + i_z).clamp(-theta_max, theta_max);
        let e_theta = theta_ref - x.zeta[1];
        let i_theta = integrate(
            &mut self.integral[2],
            e_theta,
            c.pitch_gains[2],
            INTEGRAL_LIMIT[2],
        );
        let e_psi = wrap_pi(self.heading_rad - x.zeta[2]);
        let i_psi = integrate(
            &mut self.integral[3],
            e_psi,
            c.heading_gains[2],
            INTEGRAL_LIMIT[3],
        );
        let tau = Actuation {
            tau_x_n: self.thrust_n + c.speed_gains[0] * e_u + i_u,
            tau_m_nm: c.pitch_gains[0] * e_theta - c.pitch_gains[1] * x.varpi[4] + i_theta,
            tau_n_nm: c.heading_gains[0] * e_psi - c.heading_gains[1] * x.varpi[5] + i_psi,
        };
        if self.taken >= self.window_start {
            self.sum += tau.as_vector();
        }
        self.taken += 1;
        tau
    }

    /// The trim command: the mean command over the averaging window (the nominal thrust
    /// alone if no sample was averaged).
    pub fn trim_command(&self) -> Actuation {
        let averaged = self.taken.saturating_sub(self.window_start);
        if averaged == 0 {
            return Actuation {
                tau_x_n: self.thrust_n,
                ..Actuation::default()
            };
        }
        Actuation::from_vector(&(self.sum / averaged as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuators::ActuatorModel;
    use crate::current::CurrentModel;
    use crate::onboard::ForceObserver;
    use crate::vehicle::VehicleSim;
    use crate::Dynamics;
    use murmur_common::actuators::ActuatorConfig;
    use murmur_common::params::VehicleParams;
    use murmur_common::time::SimTime;

    fn trim(duration_s: f64) -> TrimConfig {
        TrimConfig::new(duration_s)
    }

    /// Fly the trim on a buoyant vehicle with real actuators; the state at its end.
    fn fly(buoyancy_n: f64, seconds: f64) -> (VehicleState, Autopilot, ForceObserver) {
        let mut p = VehicleParams::prestero();
        p.buoyancy_n = buoyancy_n;
        let act = ActuatorModel::new(&ActuatorConfig::remus100()).unwrap();
        let mut x0 = VehicleState::rest();
        x0.eta[2] = 20.0;
        x0.varpi[0] = 1.2;
        let (ts, h) = (SimTime::from_millis(5), SimTime::from_millis(1));
        let mut sim = VehicleSim::new(
            Dynamics::new(&p).unwrap(),
            x0,
            h,
            act,
            CurrentModel::still(),
        )
        .unwrap();
        let nominal = VehicleParams::prestero();
        let thrust = -nominal.x_uu * 1.44;
        let mut ap = Autopilot::new(&trim(seconds), &x0, thrust, 0.005);
        let mut obs = ForceObserver::new(
            &nominal,
            act,
            ts,
            h,
            1.0,
            [false, false, true, false, true, false],
        )
        .unwrap();
        for k in 0..ap.samples() {
            let before = *sim.state();
            let tau = ap.command(&before);
            let rep = sim
                .advance_sample(SimTime::from_millis(5 * (k + 1)), &tau)
                .unwrap();
            obs.update(&before, &rep.positions, sim.state());
        }
        (*sim.state(), ap, obs)
    }

    #[test]
    fn a_buoyant_vehicle_is_held_level_at_depth_heading_and_speed() {
        let (x, ap, obs) = fly(306.0, 30.0);
        assert!((x.eta[2] - 20.0).abs() < 0.3, "depth {}", x.eta[2]);
        assert!(x.zeta[2].abs() < 0.02, "heading {}", x.zeta[2]);
        assert!((x.varpi[0] - 1.2).abs() < 0.05, "speed {}", x.varpi[0]);
        // Pitch and yaw rates settled (roll is unactuated: the propeller's torque rocks it).
        assert!(
            x.varpi[4].abs() < 0.02 && x.varpi[5].abs() < 0.02,
            "rates {:?}",
            x.varpi
        );
        // The fins hold a moment against the buoyancy: a non-zero trim τM.
        let tau = ap.trim_command();
        assert!(tau.tau_m_nm.abs() > 0.05, "trim {tau:?}");
        // And the onboard estimate has found the 7 N of extra buoyancy in heave.
        assert!(
            (obs.estimate()[2] + 7.0).abs() < 1.0,
            "d̂ = {:?}",
            obs.estimate()
        );
    }

    #[test]
    fn a_neutral_vehicle_trims_at_the_nominal_thrust_and_zero_fins() {
        let (x, ap, _) = fly(299.0, 20.0);
        let tau = ap.trim_command();
        assert!((x.eta[2] - 20.0).abs() < 0.1, "depth {}", x.eta[2]);
        assert!(tau.tau_n_nm.abs() < 0.05, "trim {tau:?}");
        assert!((tau.tau_x_n - 2.27).abs() < 0.3, "trim {tau:?}");
    }
}
