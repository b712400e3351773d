//! Gaussian RBF networks of eq. (14) with the adaptive laws (19)-(20).
//!
//! One network per force component f = 1..6 (W* is block-diagonal, NOTES.md). All six
//! share the basis Ω(x̄): n Gaussians Ω_l(x̄) = exp(−‖x̄ − c_l‖²/b²) whose centres lie
//! evenly on the diagonal of the input space, c_l = c_min + (c_max − c_min) l/(n−1) in
//! every component. The paper gives no network settings; these are the scenario's
//! `[controller.rbf]`.

use murmur_common::config::{RbfConfig, RbfInput};
use murmur_common::math::wrap_pi;
use murmur_common::state::VehicleState;
use nalgebra::{DMatrix, DVector, Vector6};

/// The shared Gaussian basis.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfBasis {
    input: RbfInput,
    centres: Vec<f64>,
    inv_width_sq: f64,
}

impl RbfBasis {
    /// From the scenario settings (validated by the config).
    pub fn new(cfg: &RbfConfig) -> Self {
        let n = cfg.nodes.max(1);
        let centres = (0..n)
            .map(|l| {
                if n == 1 {
                    0.5 * (cfg.centre_min + cfg.centre_max)
                } else {
                    cfg.centre_min + (cfg.centre_max - cfg.centre_min) * l as f64 / (n - 1) as f64
                }
            })
            .collect();
        Self {
            input: cfg.input,
            centres,
            inv_width_sq: 1.0 / (cfg.width * cfg.width),
        }
    }

    /// Number of nodes n.
    pub fn nodes(&self) -> usize {
        self.centres.len()
    }

    /// Eq. (14): x̄ of the chosen input kind, written into `buf` (length `input.dim()`).
    pub fn input_vector(&self, x: &VehicleState, buf: &mut [f64; 8]) -> usize {
        let w = x.omega();
        match self.input {
            RbfInput::Paper => {
                buf[..3].copy_from_slice(w.as_slice());
                buf[3..6].copy_from_slice(x.zeta.as_slice());
                6
            }
            RbfInput::WrappedAngles => {
                buf[..3].copy_from_slice(w.as_slice());
                buf[3] = wrap_pi(x.zeta[0]);
                buf[4] = x.zeta[1];
                buf[5] = wrap_pi(x.zeta[2]);
                6
            }
            RbfInput::VelocityAttitude => {
                buf[..6].copy_from_slice(x.varpi.as_slice());
                buf[6] = wrap_pi(x.zeta[0]);
                buf[7] = x.zeta[1];
                8
            }
        }
    }

    /// Ω(x̄) into `omega` (length n). Uses ‖x̄ − c 1‖² = ‖x̄‖² − 2cΣx̄ + d c², so one
    /// evaluation is O(n + d).
    pub fn evaluate(&self, x: &VehicleState, omega: &mut DVector<f64>) {
        let mut buf = [0.0; 8];
        let d = self.input_vector(x, &mut buf);
        let xs = &buf[..d];
        let sum: f64 = xs.iter().sum();
        let sum_sq: f64 = xs.iter().map(|v| v * v).sum();
        for (o, c) in omega.iter_mut().zip(&self.centres) {
            let dist_sq = (sum_sq - 2.0 * c * sum + d as f64 * c * c).max(0.0);
            *o = (-dist_sq * self.inv_width_sq).exp();
        }
    }
}

/// The six networks' weights Ŵ = [Ŵ_1 … Ŵ_6] (n × 6) and the bound estimate ε̂.
#[derive(Debug, Clone, PartialEq)]
pub struct Networks {
    /// Ŵ, column f is Ŵ_f.
    pub w_hat: DMatrix<f64>,
    /// ε̂, estimate of the reconstruction-error bound ε̄.
    pub epsilon_hat: f64,
}

impl Networks {
    /// Every weight `w0`, ε̂ = `eps0`.
    pub fn new(nodes: usize, w0: f64, eps0: f64) -> Self {
        Self {
            w_hat: DMatrix::from_element(nodes, 6, w0),
            epsilon_hat: eps0,
        }
    }

    /// Ŵ_fᵀ Ω for f = 1..6.
    pub fn outputs(&self, omega: &DVector<f64>) -> Vector6<f64> {
        Vector6::from_fn(|f, _| self.w_hat.column(f).dot(omega))
    }

    /// Eq. (19): dŴ_f/dt = ς_f (Γ2,f Ω_f − σ1 Ŵ_f), and eq. (20):
    /// dε̂/dt = ι (Γ2ᵀ tanh(Γ2/ϑ) − σ2 ε̂), advanced by forward Euler over `dt_s`.
    #[allow(clippy::too_many_arguments)]
    pub fn adapt(
        &mut self,
        gamma_2: &Vector6<f64>,
        omega: &DVector<f64>,
        varsigma: f64,
        sigma_1: f64,
        iota: f64,
        sigma_2: f64,
        vartheta: f64,
        dt_s: f64,
    ) {
        // Ŵ is column-major: column f is the f-th run of n weights (plain slices: the
        // matrix iterators cost several times the arithmetic here).
        let omega = omega.as_slice();
        // (max(1): chunks of zero length do not exist; an empty Ŵ has no chunk either way.)
        let n = self.w_hat.nrows().max(1);
        for (f, column) in self.w_hat.as_mut_slice().chunks_exact_mut(n).enumerate() {
            let g = gamma_2[f];
            for (w, o) in column.iter_mut().zip(omega) {
                *w += dt_s * varsigma * (g * o - sigma_1 * *w);
            }
        }
        let drive: f64 = gamma_2.iter().map(|g| g * (g / vartheta).tanh()).sum();
        self.epsilon_hat += dt_s * iota * (drive - sigma_2 * self.epsilon_hat);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn cfg(input: RbfInput) -> RbfConfig {
        RbfConfig {
            input,
            nodes: 5,
            centre_min: -2.0,
            centre_max: 2.0,
            width: 2.0,
        }
    }

    #[test]
    fn basis_matches_the_direct_gaussian() {
        let b = RbfBasis::new(&cfg(RbfInput::VelocityAttitude));
        let mut x = VehicleState::rest();
        x.varpi = Vector6::new(1.5, 0.1, -0.2, 0.05, 0.1, -0.3);
        x.zeta[0] = 0.1;
        x.zeta[1] = -0.2;
        let mut omega = DVector::zeros(5);
        b.evaluate(&x, &mut omega);
        let xs = [1.5, 0.1, -0.2, 0.05, 0.1, -0.3, 0.1, -0.2];
        for l in 0..5 {
            let c = -2.0 + l as f64;
            let d2: f64 = xs.iter().map(|v| (v - c) * (v - c)).sum();
            assert_relative_eq!(omega[l], (-d2 / 4.0).exp(), max_relative = 1e-12);
        }
    }

    #[test]
    fn angles_are_wrapped_only_when_asked() {
        let mut x = VehicleState::rest();
        x.zeta[2] = 10.0;
        let mut buf = [0.0; 8];
        RbfBasis::new(&cfg(RbfInput::Paper)).input_vector(&x, &mut buf);
        assert_eq!(buf[5], 10.0);
        RbfBasis::new(&cfg(RbfInput::WrappedAngles)).input_vector(&x, &mut buf);
        assert_relative_eq!(buf[5], 10.0 - 2.0 * std::f64::consts::TAU, epsilon = 1e-12);
    }

    /// One Euler step of (19)-(20) against hand-computed values.
    #[test]
    fn adaptive_laws_single_step() {
        let mut nets = Networks::new(2, 0.5, 1.0);
        let omega = DVector::from_vec(vec![0.2, 0.8]);
        let g2 = Vector6::new(0.1, 0.0, 0.0, 0.0, -0.2, 0.0);
        nets.adapt(&g2, &omega, 30.0, 0.05, 30.0, 0.05, 0.1, 0.005);
        // Ŵ_1,1: 0.5 + 0.005·30·(0.1·0.2 − 0.05·0.5) = 0.5 + 0.15·(−0.005) = 0.49925
        assert_relative_eq!(nets.w_hat[(0, 0)], 0.49925, epsilon = 1e-12);
        // Ŵ_5,2: 0.5 + 0.15·(−0.2·0.8 − 0.025) = 0.5 − 0.02775 = 0.47225
        assert_relative_eq!(nets.w_hat[(1, 4)], 0.47225, epsilon = 1e-12);
        // Ŵ_2,1 (Γ2,2 = 0): 0.5 + 0.15·(−0.025) = 0.49625
        assert_relative_eq!(nets.w_hat[(0, 1)], 0.49625, epsilon = 1e-12);
        // ε̂: 1 + 0.15·(0.1 tanh(1) + 0.2 tanh(2) − 0.05)
        let expect = 1.0 + 0.15 * (0.1 * 1f64.tanh() + 0.2 * 2f64.tanh() - 0.05);
        assert_relative_eq!(nets.epsilon_hat, expect, epsilon = 1e-12);
    }
}
