//! The plant's vector field: kinematics (1) and dynamics (2), M ϖ̇ = C(v,ω) + G(ζ) + τ.
//!
//! The body origin is the centre of buoyancy (CB); the CG sits at r_g relative to it.
//! The individual force terms live in [`crate::forces`]; this module assembles them
//! according to a [`ForceModel`] and evaluates the state derivative without heap
//! allocation, using a precomputed M⁻¹.

use crate::error::PlantError;
use murmur_common::math::EulerTrig;
use murmur_common::params::VehicleParams;
use murmur_common::{Actuation, VehicleState};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Which terms of eq. (2) the plant includes. [`Default`] is the full model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForceModel {
    /// The rigid-body Coriolis and centripetal terms −C_RB(ϖ)ϖ, with the CG offset.
    pub rigid_body_coriolis: bool,
    /// The hydrostatic restoring forces and moments G(ζ) (weight and buoyancy).
    pub hydrostatics: bool,
    /// Prestero's hydrodynamic terms: axial and cross-flow drag, body and fin lift with the
    /// Munk moment, and the added-mass cross terms (X_wq w q, …).
    pub hydrodynamics: bool,
    /// If true the plant's inertia is M = M_RB + M_A (Appendix A, M1 + M2); if false it is
    /// M_RB alone. The added-mass cross terms are switched by `hydrodynamics`, not here.
    pub added_mass: bool,
}

impl Default for ForceModel {
    fn default() -> Self {
        Self {
            rigid_body_coriolis: true,
            hydrostatics: true,
            hydrodynamics: true,
            added_mass: true,
        }
    }
}

/// The time derivative of a [`VehicleState`]: eq. (1) for η̇ and ζ̇, eq. (2) for ϖ̇.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDerivative {
    /// η̇ = R1(ζ) v, m/s (eq. (1)).
    pub eta_dot: Vector3<f64>,
    /// ζ̇ = R2(ζ) ω, rad/s (eq. (1)).
    pub zeta_dot: Vector3<f64>,
    /// ϖ̇ = M⁻¹ (C(v,ω) + G(ζ) + τ), m/s² and rad/s² (eq. (2)).
    pub varpi_dot: Vector6<f64>,
}

/// Anything that gives the state derivative for a held input τ; the RK4 integrator of
/// [`crate::integrator`] works on any such field. [`Dynamics`] is the plant's.
pub trait VectorField {
    /// The derivative ẋ = f(x, τ).
    fn derivative(&self, x: &VehicleState, tau: &Actuation) -> StateDerivative;
}

/// Prestero's REMUS 100 model with a chosen [`ForceModel`] and a precomputed M⁻¹.
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    pub(crate) params: VehicleParams,
    pub(crate) model: ForceModel,
    /// The plant's inertia (M or M_RB, see [`ForceModel::added_mass`]).
    pub(crate) m: Matrix6<f64>,
    /// Its inverse.
    pub(crate) m_inv: Matrix6<f64>,
    /// The rigid-body inertia M_RB (M1 of Appendix A), used by C_RB.
    pub(crate) m_rb: Matrix6<f64>,
    /// W − B and W r_g − B r_b of G(ζ) ([`Dynamics::hydrostatics`]).
    pub(crate) hydrostatic_lever: (f64, Vector3<f64>),
}

impl Dynamics {
    /// The full model ([`ForceModel::default`]) for `params`.
    ///
    /// # Errors
    /// [`PlantError::NonFiniteParams`] if a parameter is NaN or infinite,
    /// [`PlantError::SingularMassMatrix`] if M has no inverse.
    pub fn new(params: &VehicleParams) -> Result<Self, PlantError> {
        Self::with_model(params, ForceModel::default())
    }

    /// The model for `params` with only the terms selected by `model`.
    ///
    /// # Errors
    /// As [`Dynamics::new`].
    pub fn with_model(params: &VehicleParams, model: ForceModel) -> Result<Self, PlantError> {
        let fields = params.non_finite_fields();
        if !fields.is_empty() {
            return Err(PlantError::NonFiniteParams { fields });
        }
        let m_rb = params.rigid_body_mass_matrix();
        let m = if model.added_mass {
            params.mass_matrix()
        } else {
            m_rb
        };
        let m_inv = m.try_inverse().ok_or(PlantError::SingularMassMatrix)?;
        if m_inv.iter().any(|x| !x.is_finite()) {
            return Err(PlantError::SingularMassMatrix);
        }
        Ok(Self {
            params: params.clone(),
            model,
            m,
            m_inv,
            m_rb,
            hydrostatic_lever: Self::hydrostatic_lever(params),
        })
    }

    /// The vehicle parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The terms included.
    pub fn model(&self) -> ForceModel {
        self.model
    }

    /// The plant's inertia: M = M1 + M2 of eq. (2) and Appendix A, or M_RB = M1 if
    /// [`ForceModel::added_mass`] is off.
    pub fn mass_matrix(&self) -> &Matrix6<f64> {
        &self.m
    }

    /// The precomputed inverse of [`Dynamics::mass_matrix`].
    pub fn mass_matrix_inverse(&self) -> &Matrix6<f64> {
        &self.m_inv
    }

    /// Kinetic energy ½ ϖᵀ M ϖ with the plant's inertia, J.
    pub fn kinetic_energy(&self, varpi: &Vector6<f64>) -> f64 {
        0.5 * varpi.dot(&(self.m * varpi))
    }

    /// C(v,ω) of eq. (2): the rigid-body Coriolis/centripetal terms −C_RB(ϖ)ϖ plus
    /// Prestero's hydrodynamic terms, each included as [`ForceModel`] selects.
    pub fn coriolis_and_damping(&self, varpi: &Vector6<f64>) -> Vector6<f64> {
        let mut c = Vector6::zeros();
        if self.model.rigid_body_coriolis {
            c += self.rigid_body_coriolis(varpi);
        }
        if self.model.hydrodynamics {
            c += self.hydrodynamics(varpi);
        }
        c
    }

    /// G(ζ) of eq. (2), or zero if [`ForceModel::hydrostatics`] is off. See
    /// [`Dynamics::hydrostatics`] for the expression and its sign derivation.
    pub fn restoring(&self, zeta: &Vector3<f64>) -> Vector6<f64> {
        if self.model.hydrostatics {
            self.hydrostatics(zeta)
        } else {
            Vector6::zeros()
        }
    }

    /// [`Dynamics::restoring`] for a caller that has R1(ζ) already.
    pub(crate) fn restoring_in(&self, r1: &Matrix3<f64>) -> Vector6<f64> {
        if self.model.hydrostatics {
            self.hydrostatics_in(r1)
        } else {
            Vector6::zeros()
        }
    }

    /// The state derivative: η̇ = R1(ζ) v and ζ̇ = R2(ζ) ω (eq. (1)), and
    /// ϖ̇ = M⁻¹ (C(v,ω) + G(ζ) + τ) (eq. (2)) with τ = [τX, 0, 0, 0, τM, τN].
    /// Allocation-free; sin and cos of ζ are evaluated once for R1 and R2, and R1 is
    /// reused for G.
    pub fn derivative(&self, x: &VehicleState, tau: &Actuation) -> StateDerivative {
        let varpi = &x.varpi;
        let v = Vector3::new(varpi[0], varpi[1], varpi[2]);
        let omega = Vector3::new(varpi[3], varpi[4], varpi[5]);
        let trig = EulerTrig::new(&x.zeta);
        let r1 = trig.r1();
        let mut force = self.coriolis_and_damping(varpi) + tau.tau6();
        if self.model.hydrostatics {
            force += self.hydrostatics_in(&r1);
        }
        StateDerivative {
            eta_dot: r1 * v,
            zeta_dot: trig.r2() * omega,
            varpi_dot: self.m_inv * force,
        }
    }
}

impl VectorField for Dynamics {
    fn derivative(&self, x: &VehicleState, tau: &Actuation) -> StateDerivative {
        Dynamics::derivative(self, x, tau)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_params_are_rejected_by_name() {
        let p = VehicleParams {
            m_qq: f64::NAN,
            ..VehicleParams::prestero()
        };
        assert_eq!(
            Dynamics::new(&p),
            Err(PlantError::NonFiniteParams {
                fields: vec!["m_qq".to_string()]
            })
        );
    }

    #[test]
    fn singular_mass_matrix_is_an_error() {
        // Zero weight gives a zero mass and zero upper rows of M_RB.
        let p = VehicleParams {
            weight_n: 0.0,
            ..VehicleParams::prestero()
        };
        let model = ForceModel {
            added_mass: false,
            ..ForceModel::default()
        };
        assert_eq!(
            Dynamics::with_model(&p, model),
            Err(PlantError::SingularMassMatrix)
        );
    }

    #[test]
    fn added_mass_switch_selects_the_inertia() {
        let p = VehicleParams::prestero();
        let full = Dynamics::new(&p).unwrap();
        assert_eq!(*full.mass_matrix(), p.mass_matrix());
        let rb = Dynamics::with_model(
            &p,
            ForceModel {
                added_mass: false,
                ..ForceModel::default()
            },
        )
        .unwrap();
        assert_eq!(*rb.mass_matrix(), p.rigid_body_mass_matrix());
        let i = rb.mass_matrix() * rb.mass_matrix_inverse();
        assert!((i - Matrix6::identity()).norm() < 1e-12);
    }
}
