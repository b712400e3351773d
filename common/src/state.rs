//! The vehicle state of eq. (1)-(2) and the underactuated input.

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Full 6-DOF state: position η, attitude ζ and body velocities ϖ = [vᵀ, ωᵀ]ᵀ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// η = [x, y, z], inertial (NED) position of the body origin, m.
    pub eta: Vector3<f64>,
    /// ζ = [φ, θ, ψ], ZYX Euler angles, rad.
    pub zeta: Vector3<f64>,
    /// ϖ = [u, v, w, p, q, r], body-frame linear (m/s) and angular (rad/s) velocities.
    pub varpi: Vector6<f64>,
}

impl VehicleState {
    /// At the origin, level and at rest.
    pub fn rest() -> Self {
        Self {
            eta: Vector3::zeros(),
            zeta: Vector3::zeros(),
            varpi: Vector6::zeros(),
        }
    }

    /// Linear body velocity v = [u, v, w].
    pub fn v(&self) -> Vector3<f64> {
        self.varpi.fixed_rows::<3>(0).into_owned()
    }

    /// Angular body velocity ω = [p, q, r].
    pub fn omega(&self) -> Vector3<f64> {
        self.varpi.fixed_rows::<3>(3).into_owned()
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.eta
            .iter()
            .chain(self.zeta.iter())
            .chain(self.varpi.iter())
            .all(|x| x.is_finite())
    }
}

/// The underactuated input of the paper, τ = [τX, 0, 0, 0, τM, τN]: only the surge force
/// (N), the pitch moment (N m) and the yaw moment (N m) act.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Actuation {
    /// Surge force τX, N.
    pub tau_x_n: f64,
    /// Pitch moment τM, N m.
    pub tau_m_nm: f64,
    /// Yaw moment τN, N m.
    pub tau_n_nm: f64,
}

impl Actuation {
    /// From [τX, τM, τN].
    pub fn from_vector(t: &Vector3<f64>) -> Self {
        Self {
            tau_x_n: t[0],
            tau_m_nm: t[1],
            tau_n_nm: t[2],
        }
    }

    /// [τX, τM, τN].
    pub fn as_vector(&self) -> Vector3<f64> {
        Vector3::new(self.tau_x_n, self.tau_m_nm, self.tau_n_nm)
    }

    /// The full generalised force τ = [τX, 0, 0, 0, τM, τN].
    pub fn tau6(&self) -> Vector6<f64> {
        Vector6::new(self.tau_x_n, 0.0, 0.0, 0.0, self.tau_m_nm, self.tau_n_nm)
    }
}
