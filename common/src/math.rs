//! Frames and kinematics of eq. (1): the ZYX Euler rotation R1(ζ), the Euler-rate
//! transform R2(ζ) and the skew matrix S(ω).
//!
//! Conventions (NOTES.md): NED inertial frame (z down), body frame x forward, y starboard,
//! z down, ζ = [φ, θ, ψ] roll, pitch, yaw.

use nalgebra::{Matrix3, Vector3};

/// Eq. (1): linear-velocity rotation R1(ζ), body → inertial, so η̇ = R1(ζ) v.
pub fn r1(zeta: &Vector3<f64>) -> Matrix3<f64> {
    EulerTrig::new(zeta).r1()
}

/// Eq. (1): angular-velocity transform R2(ζ), so ζ̇ = R2(ζ) ω. Singular at θ = ±π/2.
pub fn r2(zeta: &Vector3<f64>) -> Matrix3<f64> {
    r2_of(zeta[0].sin_cos(), zeta[1].sin_cos())
}

/// The sines and cosines of ζ = [φ, θ, ψ], evaluated once for both R1(ζ) and R2(ζ) of
/// eq. (1) (the plant's and the predictor's vector fields need both, at every RK4 stage).
/// [`EulerTrig::r1`] and [`EulerTrig::r2`] are [`r1`] and [`r2`] bit for bit: the same
/// `sin_cos` values enter the same expressions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerTrig {
    /// (sin, cos) of φ, θ and ψ.
    phi: (f64, f64),
    theta: (f64, f64),
    psi: (f64, f64),
}

impl EulerTrig {
    /// sin and cos of φ, θ and ψ.
    pub fn new(zeta: &Vector3<f64>) -> Self {
        Self {
            phi: zeta[0].sin_cos(),
            theta: zeta[1].sin_cos(),
            psi: zeta[2].sin_cos(),
        }
    }

    /// R1(ζ) of eq. (1).
    pub fn r1(&self) -> Matrix3<f64> {
        let ((sphi, cphi), (sth, cth), (spsi, cpsi)) = (self.phi, self.theta, self.psi);
        #[rustfmt::skip]
        let r = Matrix3::new(
            cth * cpsi, sth * cpsi * sphi - spsi * cphi, sth * cpsi * cphi + spsi * sphi,
            cth * spsi, sth * spsi * sphi + cpsi * cphi, sth * spsi * cphi - cpsi * sphi,
            -sth,       cth * sphi,                      cth * cphi,
        );
        r
    }

    /// R2(ζ) of eq. (1).
    pub fn r2(&self) -> Matrix3<f64> {
        r2_of(self.phi, self.theta)
    }
}

/// R2 from (sin, cos) of φ and θ.
fn r2_of((sphi, cphi): (f64, f64), (sth, cth): (f64, f64)) -> Matrix3<f64> {
    let tth = sth / cth;
    #[rustfmt::skip]
    let r = Matrix3::new(
        1.0, tth * sphi,  tth * cphi,
        0.0, cphi,        -sphi,
        0.0, sphi / cth,  cphi / cth,
    );
    r
}

/// Skew-symmetric matrix S(a) with S(a) b = a × b. Eq. (6): K = S(ω).
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = angle_rad % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// SplitMix64's output function of `x` (Steele, Lea & Flood 2014): the golden-ratio increment,
/// then two xor-shift-multiplies. murmur derives every independent seed stream from the
/// scenario's seed with it, each with a salt of its own.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn zeta(phi: f64, theta: f64, psi: f64) -> Vector3<f64> {
        Vector3::new(phi, theta, psi)
    }

    proptest! {
        #[test]
        fn r1_is_orthonormal_with_det_one(phi in -3.1..3.1f64, theta in -1.5..1.5f64, psi in -10.0..10.0f64) {
            let r = r1(&zeta(phi, theta, psi));
            let i = r.transpose() * r;
            prop_assert!((i - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn skew_is_cross_product_and_skew_symmetric(a in prop::array::uniform3(-5.0..5.0f64), b in prop::array::uniform3(-5.0..5.0f64)) {
            let (a, b) = (Vector3::from(a), Vector3::from(b));
            let s = skew(&a);
            prop_assert!((s + s.transpose()).norm() < 1e-15);
            prop_assert!((s * b - a.cross(&b)).norm() < 1e-12);
        }
    }

    proptest! {
        #[test]
        fn euler_trig_is_r1_and_r2_bit_for_bit(phi in -7.0..7.0f64, theta in -1.5..1.5f64, psi in -20.0..20.0f64) {
            let z = zeta(phi, theta, psi);
            let t = EulerTrig::new(&z);
            prop_assert_eq!(t.r1(), r1(&z));
            prop_assert_eq!(t.r2(), r2(&z));
        }
    }

    /// Integrate ζ̇ = R2(ζ) ω with a smooth ω(t) and check dR1/dt = R1 S(ω) by central
    /// differences along the resulting rotation.
    #[test]
    fn r1_derivative_is_r1_times_skew_omega() {
        let omega = |t: f64| Vector3::new(0.3 * (2.0 * t).sin(), 0.2 + 0.1 * t, -0.4 * t.cos());
        let mut z = zeta(0.1, -0.2, 0.5);
        let h = 1e-4;
        let mut t = 0.0;
        // RK4 on the Euler angles to get a genuine trajectory.
        let f = |t: f64, z: &Vector3<f64>| r2(z) * omega(t);
        let step = |t: f64, z: &Vector3<f64>| {
            let k1 = f(t, z);
            let k2 = f(t + h / 2.0, &(z + k1 * h / 2.0));
            let k3 = f(t + h / 2.0, &(z + k2 * h / 2.0));
            let k4 = f(t + h, &(z + k3 * h));
            z + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * h / 6.0
        };
        for _ in 0..5000 {
            let z_prev = z;
            let z_mid = step(t, &z);
            let z_next = step(t + h, &z_mid);
            let fd = (r1(&z_next) - r1(&z_prev)) / (2.0 * h);
            let analytic = r1(&z_mid) * skew(&omega(t + h));
            assert!(
                (fd - analytic).norm() < 1e-6,
                "t={t}: {}",
                (fd - analytic).norm()
            );
            z = z_mid;
            t += h;
        }
    }

    /// R2 maps ω to ζ̇: for a constant body rate, the rotation built from the integrated
    /// Euler angles equals the exact exponential R1(ζ0) exp(S(ω) t).
    #[test]
    fn r2_maps_omega_to_euler_rates() {
        let omega = Vector3::new(0.2, -0.1, 0.3);
        let z0 = zeta(0.05, 0.1, -0.3);
        let t_end = 1.0;
        let n = 10_000;
        let h = t_end / n as f64;
        let mut z = z0;
        for _ in 0..n {
            let f = |z: &Vector3<f64>| r2(z) * omega;
            let k1 = f(&z);
            let k2 = f(&(z + k1 * h / 2.0));
            let k3 = f(&(z + k2 * h / 2.0));
            let k4 = f(&(z + k3 * h));
            z += (k1 + 2.0 * k2 + 2.0 * k3 + k4) * h / 6.0;
        }
        let exact = r1(&z0) * nalgebra::Rotation3::new(omega * t_end).into_inner();
        assert_relative_eq!(r1(&z), exact, epsilon = 1e-9);
    }

    #[test]
    fn wrap_pi_stays_in_range() {
        for k in -50..50 {
            let a = k as f64 * 0.37;
            let w = wrap_pi(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert_relative_eq!(w.sin(), a.sin(), epsilon = 1e-9);
            assert_relative_eq!(w.cos(), a.cos(), epsilon = 1e-9);
        }
    }
}
