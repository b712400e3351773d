//! The force and moment terms of eq. (2), each as a generalised force
//! [X, Y, Z, K, M, N] on the right-hand side (the sign it has there).
//!
//! These functions are unconditional; [`Dynamics::coriolis_and_damping`] and
//! [`Dynamics::restoring`] add up the ones the [`crate::ForceModel`] selects. Coefficient
//! names follow `VehicleParams` (`x_uu` is X_{u|u|}). The fin-angle and propeller terms of
//! Prestero's model are left out: the paper's τ is an abstract generalised force.

use crate::dynamics::Dynamics;
use murmur_common::math::r1;
use murmur_common::params::VehicleParams;
use nalgebra::{Matrix3, Vector3, Vector6};

impl Dynamics {
    /// The rigid-body Coriolis and centripetal terms moved to the right-hand side,
    /// −C_RB(ϖ)ϖ, with the CG offset r_g from the origin (the CB).
    ///
    /// C_RB is parametrised from M_RB (M1 of Appendix A) in Fossen's form (Handbook of
    /// Marine Craft, 2011, ch. 3; Sagatun and Fossen 1991): with
    /// [p₁; p₂] = M_RB ϖ = [m (v + ω × r_g); m r_g × v + I_o ω],
    ///
    /// −C_RB(ϖ)ϖ = [p₁ × ω; p₁ × v + p₂ × ω].
    ///
    /// This equals the standard Newton–Euler rigid-body equations about the origin
    /// (Prestero 2001, ch. 3), e.g. X: −m[−v r + w q − x_g(q² + r²) + y_g p q + z_g p r],
    /// and is skew-symmetric, so ϖᵀ(−C_RB ϖ) = 0: it conserves kinetic energy.
    pub fn rigid_body_coriolis(&self, varpi: &Vector6<f64>) -> Vector6<f64> {
        let p = self.m_rb * varpi;
        let p1 = Vector3::new(p[0], p[1], p[2]);
        let p2 = Vector3::new(p[3], p[4], p[5]);
        let v = Vector3::new(varpi[0], varpi[1], varpi[2]);
        let omega = Vector3::new(varpi[3], varpi[4], varpi[5]);
        let force = p1.cross(&omega);
        let moment = p1.cross(&v) + p2.cross(&omega);
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// Prestero's axial and cross-flow drag (quadratic, of the form X_{u|u|} u|u|):
    ///
    /// X = X_{u|u|} u|u|, Y = Y_{v|v|} v|v| + Y_{r|r|} r|r|,
    /// Z = Z_{w|w|} w|w| + Z_{q|q|} q|q|, K = K_{p|p|} p|p|,
    /// M = M_{w|w|} w|w| + M_{q|q|} q|q|, N = N_{v|v|} v|v| + N_{r|r|} r|r|.
    ///
    /// With Prestero's coefficients ϖᵀ·drag ≤ 0 for every ϖ (the cross terms Y_{r|r|},
    /// N_{v|v|}, Z_{q|q|}, M_{w|w|} are small against the diagonal ones).
    pub fn drag(&self, varpi: &Vector6<f64>) -> Vector6<f64> {
        let p = &self.params;
        let sq = |x: f64| x * x.abs();
        let (u, v, w, pr, q, r) = unpack(varpi);
        Vector6::new(
            p.x_uu * sq(u),
            p.y_vv * sq(v) + p.y_rr * sq(r),
            p.z_ww * sq(w) + p.z_qq * sq(q),
            p.k_pp * sq(pr),
            p.m_ww * sq(w) + p.m_qq * sq(q),
            p.n_vv * sq(v) + p.n_rr * sq(r),
        )
    }

    /// Prestero's body and fin lift with the Munk moment:
    /// Y = Y_uv u v, Z = Z_uw u w, M = M_uw u w, N = N_uv u v.
    pub fn lift(&self, varpi: &Vector6<f64>) -> Vector6<f64> {
        let p = &self.params;
        let (u, v, w, _, _, _) = unpack(varpi);
        Vector6::new(
            0.0,
            p.y_uv * u * v,
            p.z_uw * u * w,
            0.0,
            p.m_uw * u * w,
            p.n_uv * u * v,
        )
    }

    /// Prestero's added-mass cross terms (C_A(ϖ)ϖ written out; Y_ur, Z_uq, M_uq and
    /// N_ur also hold the fin lift, as in his table):
    ///
    /// X = X_wq w q + X_qq q q + X_vr v r + X_rr r r,
    /// Y = Y_ur u r + Y_wp w p + Y_pq p q, Z = Z_uq u q + Z_vp v p + Z_rp r p, K = 0,
    /// M = M_uq u q + M_vp v p + M_rp r p, N = N_ur u r + N_wp w p + N_pq p q.
    pub fn added_mass_cross(&self, varpi: &Vector6<f64>) -> Vector6<f64> {
        let c = &self.params;
        let (u, v, w, p, q, r) = unpack(varpi);
        Vector6::new(
            c.x_wq * w * q + c.x_qq * q * q + c.x_vr * v * r + c.x_rr * r * r,
            c.y_ur * u * r + c.y_wp * w * p + c.y_pq * p * q,
            c.z_uq * u * q + c.z_vp * v * p + c.z_rp * r * p,
            0.0,
            c.m_uq * u * q + c.m_vp * v * p + c.m_rp * r * p,
            c.n_ur * u * r + c.n_wp * w * p + c.n_pq * p * q,
        )
    }

    /// All of Prestero's hydrodynamic terms: [`Dynamics::drag`] + [`Dynamics::lift`] +
    /// [`Dynamics::added_mass_cross`]. Written out once, so that the plant's hot path
    /// does not build three vectors.
    pub fn hydrodynamics(&self, varpi: &Vector6<f64>) -> Vector6<f64> {
        let c = &self.params;
        let sq = |x: f64| x * x.abs();
        let (u, v, w, p, q, r) = unpack(varpi);
        let (uv, uw, ur, uq) = (u * v, u * w, u * r, u * q);
        let (wp, vp, rp, pq) = (w * p, v * p, r * p, p * q);
        Vector6::new(
            c.x_uu * sq(u) + c.x_wq * w * q + c.x_qq * q * q + c.x_vr * v * r + c.x_rr * r * r,
            c.y_vv * sq(v) + c.y_rr * sq(r) + c.y_uv * uv + c.y_ur * ur + c.y_wp * wp + c.y_pq * pq,
            c.z_ww * sq(w) + c.z_qq * sq(q) + c.z_uw * uw + c.z_uq * uq + c.z_vp * vp + c.z_rp * rp,
            c.k_pp * sq(p),
            c.m_ww * sq(w) + c.m_qq * sq(q) + c.m_uw * uw + c.m_uq * uq + c.m_vp * vp + c.m_rp * rp,
            c.n_vv * sq(v) + c.n_rr * sq(r) + c.n_uv * uv + c.n_ur * ur + c.n_wp * wp + c.n_pq * pq,
        )
    }

    /// Hydrostatic restoring forces and moments G(ζ) of eq. (2), always evaluated
    /// (unlike [`Dynamics::restoring`], which honours the model switch).
    ///
    /// Derived in NED from the weight and buoyancy in body axes,
    /// f_g = R1ᵀ[0, 0, W] and f_b = R1ᵀ[0, 0, −B], so with k = R1ᵀ e3 =
    /// [−sθ, cθ sφ, cθ cφ]:
    ///
    /// [f; m] = [(W − B) k; r_g × f_g + r_b × f_b] = [(W − B) k; (W r_g − B r_b) × k],
    ///
    /// which written out is X = −(W−B)sθ, Y = (W−B)cθ sφ, Z = (W−B)cθ cφ,
    /// K = (y_g W − y_b B)cθ cφ − (z_g W − z_b B)cθ sφ,
    /// M = −(z_g W − z_b B)sθ − (x_g W − x_b B)cθ cφ,
    /// N = (x_g W − x_b B)cθ sφ + (y_g W − y_b B)sθ.
    ///
    /// Prestero's printed K has −(y_g W − y_b B)cθ cφ; the cross product gives +, and the
    /// two agree for the REMUS 100, where y_g = y_b = 0.
    pub fn hydrostatics(&self, zeta: &Vector3<f64>) -> Vector6<f64> {
        self.hydrostatics_in(&r1(zeta))
    }

    /// G with R1(ζ) already evaluated: k = R1ᵀ e3, the inertial down direction in body
    /// axes, is the third row of R1.
    pub(crate) fn hydrostatics_in(&self, r1: &Matrix3<f64>) -> Vector6<f64> {
        let down_body = Vector3::new(r1[(2, 0)], r1[(2, 1)], r1[(2, 2)]);
        let (net_weight, lever) = &self.hydrostatic_lever;
        let force = down_body * *net_weight;
        let moment = lever.cross(&down_body);
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// W − B and the lever W r_g − B r_b of [`Dynamics::hydrostatics`]: parameters only,
    /// so [`Dynamics`] computes them once.
    pub(crate) fn hydrostatic_lever(p: &VehicleParams) -> (f64, Vector3<f64>) {
        let (weight, buoyancy) = (p.weight_n, p.buoyancy_n);
        let lever = Vector3::new(p.x_g, p.y_g, p.z_g) * weight
            - Vector3::new(p.x_b, p.y_b, p.z_b) * buoyancy;
        (weight - buoyancy, lever)
    }
}

/// (u, v, w, p, q, r) of ϖ.
fn unpack(varpi: &Vector6<f64>) -> (f64, f64, f64, f64, f64, f64) {
    (varpi[0], varpi[1], varpi[2], varpi[3], varpi[4], varpi[5])
}
