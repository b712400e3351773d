//! Reference trajectories η_d(t) with their first and second derivatives (Assumption 2).

use crate::config::Range;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A desired trajectory η_d(t) in the NED frame. Every variant is given by parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Reference {
    /// The paper's helix (Section 4): η_d = [R cos(ω t), R sin(ω t), c + v_z t], with
    /// R = 30 m, ω = 0.15 rad/s, v_z = 2 m/s by default.
    Helix {
        /// Radius R, m.
        #[schemars(extend("x-range" = Range::FINITE))]
        radius_m: f64,
        /// Angular rate ω, rad/s.
        #[schemars(extend("x-range" = Range::FINITE))]
        rate_rad_s: f64,
        /// Vertical speed v_z (positive down), m/s.
        #[schemars(extend("x-range" = Range::FINITE))]
        descent_m_s: f64,
        /// Centre [x, y] of the helix and its depth c at t = 0, m.
        #[schemars(extend("x-range" = Range::FINITE))]
        centre_m: [f64; 3],
    },
    /// A straight line η_d = p0 + v t.
    Line {
        /// Start point p0, m.
        #[schemars(extend("x-range" = Range::FINITE))]
        start_m: [f64; 3],
        /// Constant velocity v, m/s.
        #[schemars(extend("x-range" = Range::FINITE))]
        velocity_m_s: [f64; 3],
    },
    /// A circle at constant depth: η_d = [cx + R cos(ω t), cy + R sin(ω t), depth].
    Circle {
        /// Radius R, m.
        #[schemars(extend("x-range" = Range::FINITE))]
        radius_m: f64,
        /// Angular rate ω, rad/s.
        #[schemars(extend("x-range" = Range::FINITE))]
        rate_rad_s: f64,
        /// Centre [cx, cy], m.
        #[schemars(extend("x-range" = Range::FINITE))]
        centre_m: [f64; 2],
        /// Depth, m (positive down).
        #[schemars(extend("x-range" = Range::FINITE))]
        depth_m: f64,
    },
}

impl Default for Reference {
    fn default() -> Self {
        Reference::Helix {
            radius_m: 30.0,
            rate_rad_s: 0.15,
            descent_m_s: 2.0,
            centre_m: [0.0, 0.0, 0.0],
        }
    }
}

/// η_d, η̇_d and η̈_d at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    /// η_d, m.
    pub eta_d: Vector3<f64>,
    /// η̇_d, m/s.
    pub eta_d_dot: Vector3<f64>,
    /// η̈_d, m/s².
    pub eta_d_ddot: Vector3<f64>,
}

impl Reference {
    /// Evaluate the trajectory at time `t_s` seconds.
    pub fn at(&self, t_s: f64) -> ReferencePoint {
        match *self {
            Reference::Helix {
                radius_m: r,
                rate_rad_s: w,
                descent_m_s: vz,
                centre_m: c,
            } => {
                let (s, co) = (w * t_s).sin_cos();
                ReferencePoint {
                    eta_d: Vector3::new(c[0] + r * co, c[1] + r * s, c[2] + vz * t_s),
                    eta_d_dot: Vector3::new(-r * w * s, r * w * co, vz),
                    eta_d_ddot: Vector3::new(-r * w * w * co, -r * w * w * s, 0.0),
                }
            }
            Reference::Line {
                start_m: p0,
                velocity_m_s: v,
            } => {
                let p0 = Vector3::from(p0);
                let v = Vector3::from(v);
                ReferencePoint {
                    eta_d: p0 + v * t_s,
                    eta_d_dot: v,
                    eta_d_ddot: Vector3::zeros(),
                }
            }
            Reference::Circle {
                radius_m: r,
                rate_rad_s: w,
                centre_m: c,
                depth_m: d,
            } => {
                let (s, co) = (w * t_s).sin_cos();
                ReferencePoint {
                    eta_d: Vector3::new(c[0] + r * co, c[1] + r * s, d),
                    eta_d_dot: Vector3::new(-r * w * s, r * w * co, 0.0),
                    eta_d_ddot: Vector3::new(-r * w * w * co, -r * w * w * s, 0.0),
                }
            }
        }
    }

    /// Every parameter with its name, for validation.
    pub fn numeric_fields(&self) -> Vec<(&'static str, f64)> {
        match self {
            Reference::Helix {
                radius_m,
                rate_rad_s,
                descent_m_s,
                centre_m,
            } => vec![
                ("reference.radius_m", *radius_m),
                ("reference.rate_rad_s", *rate_rad_s),
                ("reference.descent_m_s", *descent_m_s),
                ("reference.centre_m[0]", centre_m[0]),
                ("reference.centre_m[1]", centre_m[1]),
                ("reference.centre_m[2]", centre_m[2]),
            ],
            Reference::Line {
                start_m,
                velocity_m_s,
            } => vec![
                ("reference.start_m[0]", start_m[0]),
                ("reference.start_m[1]", start_m[1]),
                ("reference.start_m[2]", start_m[2]),
                ("reference.velocity_m_s[0]", velocity_m_s[0]),
                ("reference.velocity_m_s[1]", velocity_m_s[1]),
                ("reference.velocity_m_s[2]", velocity_m_s[2]),
            ],
            Reference::Circle {
                radius_m,
                rate_rad_s,
                centre_m,
                depth_m,
            } => vec![
                ("reference.radius_m", *radius_m),
                ("reference.rate_rad_s", *rate_rad_s),
                ("reference.centre_m[0]", centre_m[0]),
                ("reference.centre_m[1]", centre_m[1]),
                ("reference.depth_m", *depth_m),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Derivatives match central differences for every trajectory kind.
    #[test]
    fn derivatives_match_finite_differences() {
        let refs = [
            Reference::default(),
            Reference::Line {
                start_m: [1.0, 2.0, 3.0],
                velocity_m_s: [1.5, -0.5, 0.2],
            },
            Reference::Circle {
                radius_m: 20.0,
                rate_rad_s: 0.1,
                centre_m: [5.0, -5.0],
                depth_m: 10.0,
            },
        ];
        let h = 1e-5;
        for r in &refs {
            for k in 0..20 {
                let t = 0.7 * k as f64;
                let (a, b, c) = (r.at(t - h), r.at(t), r.at(t + h));
                let d1 = (c.eta_d - a.eta_d) / (2.0 * h);
                let d2 = (c.eta_d_dot - a.eta_d_dot) / (2.0 * h);
                assert!((d1 - b.eta_d_dot).norm() < 1e-6, "{r:?} t={t}");
                assert!((d2 - b.eta_d_ddot).norm() < 1e-6, "{r:?} t={t}");
            }
        }
    }

    #[test]
    fn paper_helix_starts_at_thirty_zero_zero() {
        let p = Reference::default().at(0.0);
        assert_eq!(p.eta_d, Vector3::new(30.0, 0.0, 0.0));
    }
}
