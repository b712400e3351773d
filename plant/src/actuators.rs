//! The REMUS 100's actuators: what turns a commanded τ = [τX, τM, τN] into the force the
//! vehicle really feels (config: [`murmur_common::actuators::ActuatorConfig`]).
//!
//! Once per sample, in this order ([`ActuatorModel::command`]):
//! 1. **allocate** ([`ActuatorModel::allocate`]): the positions that would give τ exactly at
//!    the vehicle's surge speed through the water u_r:
//!    n = sign(τX) √(|τX| / c) for the propeller X_prop = c n|n|,
//!    δs = τM / (M_uuδs u_r²), δr = τN / (N_uuδr u_r²) (Prestero 2001; at u_r = 0 any
//!    non-zero moment asks for an infinite angle);
//! 2. **limit** ([`ActuatorModel::limit`]): |δ| ≤ δ_max, |n| ≤ n_max, then the rate
//!    limits |Δδ| ≤ δ̇_max T_s and |Δn| ≤ ṅ_max T_s from the previous positions; an axis is
//!    **saturated** in this sample if the limited position differs from the demand;
//! 3. **force** ([`ActuatorModel::force`]): the generalised force of the held positions,
//!    τ = [c n|n|, Y_uuδr u_r² δr, Z_uuδs u_r² δs, c_K n|n|, M_uuδs u_r² δs, N_uuδr u_r² δr]
//!    (the side forces and the roll torque only if configured). The plant evaluates it
//!    inside every RK4 stage with that stage's u_r ([`crate::vehicle::VehicleField`]), so
//!    the moment shrinks as the vehicle slows down: **the achievable moment is
//!    |M_uuδs| u_r² δ_max, zero at rest**.
//!
//! A model built from a config with `enabled = false` is [`ActuatorModel::Ideal`]: τ passes
//! through untouched and is never saturated (the paper's assumption).

use murmur_common::actuators::{ActuatorConfig, ThrustConfig};
use murmur_common::config::FieldError;
use murmur_common::state::Actuation;
use nalgebra::{Vector3, Vector6};

/// rpm → rad/s.
const RPM_TO_RAD_S: f64 = std::f64::consts::PI / 30.0;

/// Why an actuator model cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid actuator configuration: {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
pub struct ActuatorError(pub Vec<FieldError>);

/// Where the actuators are: propeller speed and fin angles (or, for a thrust model without a
/// propeller, the surge force itself; for [`ActuatorModel::Ideal`], τ itself).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorState {
    /// Surge force for [`Thrust::Direct`] / [`Thrust::Limit`] and the ideal model, N;
    /// unused for a propeller.
    pub x_n: f64,
    /// Pitch moment τM of the ideal model, N m (unused otherwise).
    pub m_nm: f64,
    /// Yaw moment τN of the ideal model, N m (unused otherwise).
    pub n_nm: f64,
    /// Propeller speed n, rad/s (propeller model only).
    pub n_rad_s: f64,
    /// Stern-plane angle δs, rad.
    pub delta_s_rad: f64,
    /// Rudder angle δr, rad.
    pub delta_r_rad: f64,
}

impl ActuatorState {
    /// The positions a sensor report carries: [δs rad, δr rad, n rad/s].
    pub fn reported(&self) -> [f64; 3] {
        [self.delta_s_rad, self.delta_r_rad, self.n_rad_s]
    }

    /// The positions a model starts from with a report's [δs, δr, n] (the other fields 0).
    pub fn from_reported(p: [f64; 3]) -> Self {
        Self {
            delta_s_rad: p[0],
            delta_r_rad: p[1],
            n_rad_s: p[2],
            ..Self::default()
        }
    }
}

/// Which axes of [τX, τM, τN] could not be met in a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Saturation {
    /// τX (thrust or rpm limit, or rpm rate limit).
    pub x: bool,
    /// τM (stern-plane angle or rate limit, or no flow).
    pub m: bool,
    /// τN (rudder angle or rate limit, or no flow).
    pub n: bool,
}

impl Saturation {
    /// As [x, m, n].
    pub fn as_array(&self) -> [bool; 3] {
        [self.x, self.m, self.n]
    }

    /// True if any axis saturated.
    pub fn any(&self) -> bool {
        self.x || self.m || self.n
    }
}

/// The outcome of one sample's [`ActuatorModel::command`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorOutput {
    /// The positions held over the sample.
    pub state: ActuatorState,
    /// Which axes could not be met.
    pub saturated: Saturation,
    /// The [τX, τM, τN] those positions give at the sample's start (at its u_r).
    pub achieved: Actuation,
}

/// How τX is produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Thrust {
    /// As commanded.
    Direct,
    /// |τX| ≤ `max_n`.
    Limit {
        /// X_max, N.
        max_n: f64,
    },
    /// X_prop = c n|n|, |n| ≤ n_max, |ṅ| ≤ ṅ_max, K_prop = c_K n|n|.
    Propeller {
        /// c, N/(rad/s)².
        c: f64,
        /// n_max, rad/s.
        n_max_rad_s: f64,
        /// c_K, N m/(rad/s)².
        c_k: f64,
        /// ṅ_max, rad/s², if limited.
        rate_rad_s2: Option<f64>,
    },
}

/// The fins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fins {
    /// δ_max, rad.
    pub max_rad: f64,
    /// M_uuδs, kg/rad.
    pub m_uu_delta_s: f64,
    /// N_uuδr, kg/rad.
    pub n_uu_delta_r: f64,
    /// Y_uuδr, kg/(m rad) (0 if side forces are off).
    pub y_uu_delta_r: f64,
    /// Z_uuδs, kg/(m rad) (0 if side forces are off).
    pub z_uu_delta_s: f64,
    /// δ̇_max, rad/s, if limited.
    pub rate_rad_s: Option<f64>,
}

/// The actuator model: ideal, or thrust and fins with their limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorModel {
    /// τ as commanded (the paper).
    Ideal,
    /// The REMUS 100's propeller (or a thrust limit) and fins.
    Limited {
        /// τX.
        thrust: Thrust,
        /// τM and τN.
        fins: Fins,
    },
}

impl ActuatorModel {
    /// From the config.
    ///
    /// # Errors
    /// [`ActuatorError`] naming each bad field (under `vehicle.actuators`).
    pub fn new(cfg: &ActuatorConfig) -> Result<Self, ActuatorError> {
        let errs = cfg.validate("vehicle.actuators");
        if !errs.is_empty() {
            return Err(ActuatorError(errs));
        }
        if !cfg.enabled {
            return Ok(Self::Ideal);
        }
        let thrust = match cfg.thrust {
            ThrustConfig::Unlimited => Thrust::Direct,
            ThrustConfig::Limit { max_n } => Thrust::Limit { max_n },
            ThrustConfig::Propeller {
                coefficient,
                max_rpm,
                torque_coefficient,
                rate_limit_rpm_s,
            } => Thrust::Propeller {
                c: coefficient,
                n_max_rad_s: max_rpm * RPM_TO_RAD_S,
                c_k: torque_coefficient,
                rate_rad_s2: rate_limit_rpm_s.map(|r| r * RPM_TO_RAD_S),
            },
        };
        let f = &cfg.fins;
        let side = if f.side_forces { 1.0 } else { 0.0 };
        let fins = Fins {
            max_rad: f.max_angle_deg.to_radians(),
            m_uu_delta_s: f.m_uu_delta_s,
            n_uu_delta_r: f.n_uu_delta_r,
            y_uu_delta_r: side * f.y_uu_delta_r,
            z_uu_delta_s: side * f.z_uu_delta_s,
            rate_rad_s: f.rate_limit_deg_s.map(f64::to_radians),
        };
        Ok(Self::Limited { thrust, fins })
    }

    /// True for [`ActuatorModel::Ideal`].
    pub fn is_ideal(&self) -> bool {
        matches!(self, Self::Ideal)
    }

    /// Step 1: the positions that give `tau` exactly at surge speed through the water
    /// `u_r`, with no limit. At u_r = 0 a non-zero moment asks for ±∞ (which step 2
    /// saturates). For [`ActuatorModel::Ideal`] the τ itself is carried in the state.
    pub fn allocate(&self, tau: &Actuation, u_r: f64) -> ActuatorState {
        let ideal = ActuatorState {
            x_n: tau.tau_x_n,
            m_nm: tau.tau_m_nm,
            n_nm: tau.tau_n_nm,
            ..ActuatorState::default()
        };
        let Self::Limited { thrust, fins } = self else {
            return ideal;
        };
        let u2 = u_r * u_r;
        let angle = |moment: f64, coef: f64| {
            let gain = coef * u2;
            if moment == 0.0 {
                0.0
            } else if gain == 0.0 {
                f64::INFINITY.copysign(moment * coef)
            } else {
                moment / gain
            }
        };
        let (x_n, n_rad_s) = match *thrust {
            Thrust::Direct | Thrust::Limit { .. } => (tau.tau_x_n, 0.0),
            Thrust::Propeller { c, .. } => {
                (0.0, (tau.tau_x_n.abs() / c).sqrt().copysign(tau.tau_x_n))
            }
        };
        ActuatorState {
            x_n,
            n_rad_s,
            delta_s_rad: angle(tau.tau_m_nm, fins.m_uu_delta_s),
            delta_r_rad: angle(tau.tau_n_nm, fins.n_uu_delta_r),
            ..ActuatorState::default()
        }
    }

    /// Step 2: the demand limited in position and, from `previous` over `dt_s`, in rate,
    /// with the axes that were cut.
    pub fn limit(
        &self,
        demand: &ActuatorState,
        previous: &ActuatorState,
        dt_s: f64,
    ) -> (ActuatorState, Saturation) {
        let Self::Limited { thrust, fins } = self else {
            return (*demand, Saturation::default());
        };
        let clamp = |want: f64, max: f64, prev: f64, rate: Option<f64>| {
            let mut x = want.clamp(-max, max);
            if let Some(r) = rate {
                let step = r * dt_s;
                x = x.clamp(prev - step, prev + step);
            }
            x
        };
        let mut out = *demand;
        let mut sat = Saturation::default();
        match *thrust {
            Thrust::Direct => {}
            Thrust::Limit { max_n } => {
                out.x_n = demand.x_n.clamp(-max_n, max_n);
                sat.x = out.x_n != demand.x_n;
            }
            Thrust::Propeller {
                n_max_rad_s,
                rate_rad_s2,
                ..
            } => {
                out.n_rad_s = clamp(demand.n_rad_s, n_max_rad_s, previous.n_rad_s, rate_rad_s2);
                sat.x = out.n_rad_s != demand.n_rad_s;
            }
        }
        out.delta_s_rad = clamp(
            demand.delta_s_rad,
            fins.max_rad,
            previous.delta_s_rad,
            fins.rate_rad_s,
        );
        out.delta_r_rad = clamp(
            demand.delta_r_rad,
            fins.max_rad,
            previous.delta_r_rad,
            fins.rate_rad_s,
        );
        sat.m = out.delta_s_rad != demand.delta_s_rad;
        sat.n = out.delta_r_rad != demand.delta_r_rad;
        (out, sat)
    }

    /// Step 3: the generalised force [X, Y, Z, K, M, N] of the positions `state` at surge
    /// speed through the water `u_r`.
    pub fn force(&self, state: &ActuatorState, u_r: f64) -> Vector6<f64> {
        let Self::Limited { thrust, fins } = self else {
            return Vector6::new(state.x_n, 0.0, 0.0, 0.0, state.m_nm, state.n_nm);
        };
        let (x, k) = match *thrust {
            Thrust::Direct | Thrust::Limit { .. } => (state.x_n, 0.0),
            Thrust::Propeller { c, c_k, .. } => {
                let nn = state.n_rad_s * state.n_rad_s.abs();
                (c * nn, c_k * nn)
            }
        };
        let u2 = u_r * u_r;
        let (ds, dr) = (state.delta_s_rad, state.delta_r_rad);
        Vector6::new(
            x,
            fins.y_uu_delta_r * u2 * dr,
            fins.z_uu_delta_s * u2 * ds,
            k,
            fins.m_uu_delta_s * u2 * ds,
            fins.n_uu_delta_r * u2 * dr,
        )
    }

    /// Steps 1–3 for one sample: allocate `tau` at `u_r`, limit from `previous` over
    /// `dt_s`, and report the achieved [τX, τM, τN] at `u_r`.
    pub fn command(
        &self,
        tau: &Actuation,
        u_r: f64,
        previous: &ActuatorState,
        dt_s: f64,
    ) -> ActuatorOutput {
        let demand = self.allocate(tau, u_r);
        let (state, saturated) = self.limit(&demand, previous, dt_s);
        let f = self.force(&state, u_r);
        ActuatorOutput {
            state,
            saturated,
            achieved: Actuation {
                tau_x_n: f[0],
                tau_m_nm: f[4],
                tau_n_nm: f[5],
            },
        }
    }

    /// The largest |τX|, |τM|, |τN| the position limits allow at surge speed `u_r`
    /// (∞ for an ideal axis). Used to clip a law's demand to what the vehicle can do.
    pub fn authority(&self, u_r: f64) -> Vector3<f64> {
        let Self::Limited { thrust, fins } = self else {
            return Vector3::repeat(f64::INFINITY);
        };
        let x = match *thrust {
            Thrust::Direct => f64::INFINITY,
            Thrust::Limit { max_n } => max_n,
            Thrust::Propeller { c, n_max_rad_s, .. } => c * n_max_rad_s * n_max_rad_s,
        };
        let u2 = u_r * u_r;
        Vector3::new(
            x,
            (fins.m_uu_delta_s * u2 * fins.max_rad).abs(),
            (fins.n_uu_delta_r * u2 * fins.max_rad).abs(),
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use murmur_common::actuators::{FinConfig, ThrustConfig};

    fn remus() -> ActuatorModel {
        ActuatorModel::new(&ActuatorConfig::remus100()).unwrap()
    }

    fn tau(x: f64, m: f64, n: f64) -> Actuation {
        Actuation {
            tau_x_n: x,
            tau_m_nm: m,
            tau_n_nm: n,
        }
    }

    #[test]
    fn tau_to_fin_angle_to_moment_round_trip_below_the_limit() {
        let a = remus();
        let u = 1.5;
        // 2 N m of pitch and −1.5 N m of yaw need |δ| = 2/(6.15·2.25) = 0.145 rad < 20°.
        let out = a.command(&tau(2.5, 2.0, -1.5), u, &ActuatorState::default(), 0.005);
        assert!(!out.saturated.any());
        assert_relative_eq!(out.state.delta_s_rad, 2.0 / (-6.15 * 2.25), epsilon = 1e-15);
        assert_relative_eq!(out.achieved.tau_x_n, 2.5, epsilon = 1e-12);
        assert_relative_eq!(out.achieved.tau_m_nm, 2.0, epsilon = 1e-12);
        assert_relative_eq!(out.achieved.tau_n_nm, -1.5, epsilon = 1e-12);
        // 2.5 N at c = 1.569759e−4 is n = 126.2 rad/s = 1205 rpm.
        assert_relative_eq!(
            out.state.n_rad_s,
            (2.5f64 / 1.569759e-4).sqrt(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn saturation_at_the_limit() {
        let a = remus();
        let u = 1.5;
        let out = a.command(&tau(10.0, 50.0, -50.0), u, &ActuatorState::default(), 0.005);
        assert_eq!(
            out.saturated,
            Saturation {
                x: true,
                m: true,
                n: true
            }
        );
        let dmax = 20f64.to_radians();
        assert_relative_eq!(out.state.delta_s_rad.abs(), dmax);
        let max = a.authority(u);
        // ≈ 4.0 N of thrust and 6.15 · 2.25 · 0.349 = 4.83 N m of moment.
        assert_relative_eq!(out.achieved.tau_x_n, max[0], epsilon = 1e-12);
        assert_relative_eq!(max[0], 4.003, epsilon = 1e-3);
        assert_relative_eq!(out.achieved.tau_m_nm, max[1], epsilon = 1e-12);
        assert_relative_eq!(out.achieved.tau_n_nm, -max[2], epsilon = 1e-12);
        assert_relative_eq!(max[1], 6.15 * 2.25 * dmax, epsilon = 1e-12);
    }

    #[test]
    fn zero_authority_at_rest() {
        let a = remus();
        let out = a.command(&tau(0.0, 1.0, -1.0), 0.0, &ActuatorState::default(), 0.005);
        assert!(out.saturated.m && out.saturated.n && !out.saturated.x);
        assert_eq!(out.achieved.tau_m_nm, 0.0);
        assert_eq!(out.achieved.tau_n_nm, 0.0);
        assert_eq!(a.authority(0.0)[1], 0.0);
        // No moment asked, no deflection, not saturated.
        let out = a.command(&tau(0.0, 0.0, 0.0), 0.0, &ActuatorState::default(), 0.005);
        assert!(!out.saturated.any());
        assert_eq!(out.state.delta_s_rad, 0.0);
    }

    #[test]
    fn rate_limit_slews_the_fins_and_the_propeller() {
        let cfg = ActuatorConfig {
            enabled: true,
            thrust: ThrustConfig::Propeller {
                coefficient: 1.569759e-4,
                max_rpm: 1525.0,
                torque_coefficient: 0.0,
                rate_limit_rpm_s: Some(600.0),
            },
            fins: FinConfig {
                rate_limit_deg_s: Some(10.0),
                ..FinConfig::default()
            },
        };
        let a = ActuatorModel::new(&cfg).unwrap();
        let mut s = ActuatorState::default();
        // Ask for +20° of stern plane (a negative pitch moment) and full thrust: 10°/s
        // gives 0.05° per 5 ms sample, 600 rpm/s gives 3 rpm.
        let want = tau(4.0, -6.15 * 2.25 * 20f64.to_radians(), 0.0);
        for k in 1..=100 {
            let out = a.command(&want, 1.5, &s, 0.005);
            assert!(out.saturated.m && out.saturated.x, "sample {k}");
            assert_relative_eq!(
                out.state.delta_s_rad,
                (0.05 * k as f64).to_radians(),
                epsilon = 1e-12
            );
            assert_relative_eq!(
                out.state.n_rad_s,
                3.0 * k as f64 * RPM_TO_RAD_S,
                epsilon = 1e-9
            );
            s = out.state;
        }
        // After 2 s the fin has reached 20° less a sample: the next samples reach it.
        for _ in 0..300 {
            s = a.command(&want, 1.5, &s, 0.005).state;
        }
        let out = a.command(&want, 1.5, &s, 0.005);
        assert_relative_eq!(out.state.delta_s_rad, 20f64.to_radians(), epsilon = 1e-12);
    }

    #[test]
    fn ideal_passes_tau_through() {
        let a = ActuatorModel::new(&ActuatorConfig::default()).unwrap();
        assert!(a.is_ideal());
        let t = tau(5017.0, -4876.0, 3963.0);
        let out = a.command(&t, 0.0, &ActuatorState::default(), 0.005);
        assert_eq!(out.achieved, t);
        assert!(!out.saturated.any());
        assert_eq!(a.force(&out.state, 0.0), t.tau6());
    }

    #[test]
    fn side_forces_and_roll_torque_follow_the_positions() {
        let a = remus();
        let s = ActuatorState {
            n_rad_s: 150.0,
            delta_s_rad: 0.1,
            delta_r_rad: -0.2,
            ..ActuatorState::default()
        };
        let f = a.force(&s, 1.2);
        assert_relative_eq!(f[1], 9.64 * 1.44 * -0.2, epsilon = 1e-12);
        assert_relative_eq!(f[2], -9.64 * 1.44 * 0.1, epsilon = 1e-12);
        assert_relative_eq!(f[3], -2.242e-5 * 150.0 * 150.0, epsilon = 1e-12);
    }

    #[test]
    fn bad_config_is_an_error_naming_the_field() {
        let mut cfg = ActuatorConfig::remus100();
        cfg.fins.max_angle_deg = -1.0;
        let err = ActuatorModel::new(&cfg).unwrap_err();
        assert!(
            err.to_string()
                .contains("vehicle.actuators.fins.max_angle_deg"),
            "{err}"
        );
    }
}
