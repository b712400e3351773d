//! Prescribed performance: the performance functions μ_i(t) and the funnel
//! −δ1,i μ_i(t) < s_i(t) < δ2,i μ_i(t) of Section 3, Step 1.

use crate::config::PerformanceConfig;
use nalgebra::Vector3;
use serde::Serialize;

/// The three performance functions μ_i(t) = (μ_i,0 − μ_i,∞) e^{−g_i t} + μ_i,∞ and the
/// funnel shape constants δ1,i, δ2,i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Funnel {
    /// δ1,i, lower-bound scale, 0 < δ1,i ≤ 1.
    pub delta_1: Vector3<f64>,
    /// δ2,i, upper-bound scale, 0 < δ2,i ≤ 1.
    pub delta_2: Vector3<f64>,
    /// Decay rates g_i > 0, 1/s.
    pub g: Vector3<f64>,
    /// μ_i,0 > μ_i,∞, m.
    pub mu_0: Vector3<f64>,
    /// μ_i,∞ > 0, m.
    pub mu_inf: Vector3<f64>,
}

/// Which side of the funnel an error left by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// s_i ≤ −δ1,i μ_i.
    Lower,
    /// s_i ≥ δ2,i μ_i.
    Upper,
}

impl Funnel {
    /// From the scenario's performance settings.
    pub fn new(p: &PerformanceConfig) -> Self {
        Self {
            delta_1: Vector3::from(p.delta_1),
            delta_2: Vector3::from(p.delta_2),
            g: Vector3::from(p.g),
            mu_0: Vector3::from(p.mu_0),
            mu_inf: Vector3::from(p.mu_inf),
        }
    }

    /// μ(t), m.
    pub fn mu(&self, t_s: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            (self.mu_0[i] - self.mu_inf[i]) * (-self.g[i] * t_s).exp() + self.mu_inf[i]
        })
    }

    /// μ̇(t) = −g (μ0 − μ∞) e^{−g t}, m/s.
    pub fn mu_dot(&self, t_s: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            -self.g[i] * (self.mu_0[i] - self.mu_inf[i]) * (-self.g[i] * t_s).exp()
        })
    }

    /// Lower bounds −δ1,i μ_i(t), m.
    pub fn lower(&self, t_s: f64) -> Vector3<f64> {
        -self.delta_1.component_mul(&self.mu(t_s))
    }

    /// Upper bounds δ2,i μ_i(t), m.
    pub fn upper(&self, t_s: f64) -> Vector3<f64> {
        self.delta_2.component_mul(&self.mu(t_s))
    }

    /// The first axis (0-based) whose error is on or outside the funnel at `t_s`, with the
    /// side it left by. A non-finite error counts as outside (upper).
    pub fn violation(&self, t_s: f64, s: &Vector3<f64>) -> Option<(usize, Side)> {
        let (lo, hi) = (self.lower(t_s), self.upper(t_s));
        (0..3).find_map(|i| {
            if !s[i].is_finite() || s[i] >= hi[i] {
                Some((i, Side::Upper))
            } else if s[i] <= lo[i] {
                Some((i, Side::Lower))
            } else {
                None
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Funnel {
        Funnel::new(&PerformanceConfig::paper())
    }

    #[test]
    fn mu_starts_at_mu0_and_decays_to_mu_inf() {
        let f = paper();
        assert_eq!(f.mu(0.0), f.mu_0);
        assert!((f.mu(100.0) - f.mu_inf).norm() < 1e-9);
    }

    #[test]
    fn mu_dot_matches_finite_difference() {
        let f = paper();
        let h = 1e-6;
        for k in 0..10 {
            let t = k as f64 * 0.9;
            let fd = (f.mu(t + h) - f.mu(t - h)) / (2.0 * h);
            assert!((fd - f.mu_dot(t)).norm() < 1e-6);
        }
    }

    #[test]
    fn violation_names_axis_and_side() {
        let f = paper();
        assert_eq!(f.violation(0.0, &Vector3::new(15.0, 5.0, 5.0)), None);
        assert_eq!(
            f.violation(0.0, &Vector3::new(0.0, 7.0, 0.0)),
            Some((1, Side::Upper))
        );
        assert_eq!(
            f.violation(0.0, &Vector3::new(0.0, 0.0, -7.5)),
            Some((2, Side::Lower))
        );
        assert_eq!(
            f.violation(0.0, &Vector3::new(f64::NAN, 0.0, 0.0)),
            Some((0, Side::Upper))
        );
    }
}
