//! murmur's frames in Foxglove's convention.
//!
//! murmur simulates in NED (x north, y east, z down) with a body frame x forward,
//! y starboard, z down (FRD) and ZYX Euler angles ζ = [φ, θ, ψ] (`murmur_common::math`).
//! Foxglove's 3-D panel, like ROS (REP 103), expects a z-up world (ENU: x east, y north,
//! z up) and a z-up body (FLU: x forward, y left, z up). Every pose a recording or the live
//! view publishes is converted here, so that the vehicle is upright in the 3-D panel and
//! every viewer shows the same thing:
//!
//! - position: `p_ENU = C · η` with `C = [[0, 1, 0], [1, 0, 0], [0, 0, −1]]`, i.e.
//!   `(x_ENU, y_ENU, z_ENU) = (y, x, −z)`: east, north, height (= −depth);
//! - orientation: `R_ENU←FLU = C · R1(ζ) · D` with `D = diag(1, −1, −1)` (FLU → FRD), as
//!   the quaternion `q_C ⊗ q(ζ) ⊗ q_D`, where `q(ζ) = q_z(ψ) q_y(θ) q_x(φ)`, `q_C` is the
//!   180° turn about (x + y)/√2 and `q_D` the 180° turn about x.
//!
//! So the frame `world` of the recordings is ENU with its origin at murmur's NED origin,
//! and `vehicle` is the body in FLU. Both `C` and `D` are proper rotations (det = +1), so
//! nothing is mirrored.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// `C`: NED → ENU, a proper rotation (180° about (x + y)/√2).
pub fn ned_to_enu() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// `D`: FLU → FRD (and back), 180° about x.
pub fn flu_to_frd() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

/// A NED position (η, m) in ENU, m.
pub fn position_enu(eta: [f64; 3]) -> [f64; 3] {
    [eta[1], eta[0], -eta[2]]
}

/// The orientation of the FLU body in the ENU world for ZYX Euler angles
/// `zeta = [φ, θ, ψ]` of the FRD body in NED.
pub fn orientation_enu_flu(zeta: [f64; 3]) -> UnitQuaternion<f64> {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // q_C: 180° about (1, 1, 0)/√2; q_D: 180° about x (nalgebra: w, i, j, k).
    let q_c = UnitQuaternion::new_unchecked(Quaternion::new(0.0, h, h, 0.0));
    let q_d = UnitQuaternion::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0));
    // from_euler_angles(roll, pitch, yaw) is Rz(yaw) Ry(pitch) Rx(roll): murmur's ZYX R1.
    let q = UnitQuaternion::from_euler_angles(zeta[0], zeta[1], zeta[2]);
    q_c * q * q_d
}

/// Heading and pitch of a velocity `v` in NED (the orientation of a body moving along `v`
/// with no roll), as ζ = [0, θ, ψ]; [0, 0, 0] for a zero velocity.
pub fn zeta_along(v: Vector3<f64>) -> [f64; 3] {
    let horizontal = v.x.hypot(v.y);
    if horizontal == 0.0 && v.z == 0.0 {
        return [0.0; 3];
    }
    // θ > 0 is nose up, i.e. towards −z in NED.
    [0.0, (-v.z).atan2(horizontal), v.y.atan2(v.x)]
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use murmur_common::math::r1;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

    #[test]
    fn both_fixed_rotations_are_proper() {
        assert_relative_eq!(ned_to_enu().determinant(), 1.0);
        assert_relative_eq!(flu_to_frd().determinant(), 1.0);
    }

    #[test]
    fn the_quaternion_is_c_r1_d_for_any_attitude() {
        for zeta in [
            [0.0, 0.0, 0.0],
            [0.3, -0.2, 1.1],
            [-2.5, 1.2, -3.0],
            [3.1, -1.4, 6.0],
        ] {
            let want = ned_to_enu() * r1(&Vector3::from(zeta)) * flu_to_frd();
            let got = orientation_enu_flu(zeta).to_rotation_matrix().into_inner();
            assert_relative_eq!(got, want, epsilon = 1e-12);
        }
    }

    #[test]
    fn heading_north_points_along_enu_y_and_east_along_enu_x() {
        let fwd = Vector3::x();
        let north = orientation_enu_flu([0.0, 0.0, 0.0]) * fwd;
        assert_relative_eq!(north, Vector3::new(0.0, 1.0, 0.0), epsilon = 1e-12);
        let east = orientation_enu_flu([0.0, 0.0, FRAC_PI_2]) * fwd;
        assert_relative_eq!(east, Vector3::new(1.0, 0.0, 0.0), epsilon = 1e-12);
        // Nose up (θ > 0 in NED) is up (+z) in ENU; the body's up is ENU up when level.
        let up = orientation_enu_flu([0.0, FRAC_PI_4, 0.0]) * fwd;
        assert!(up.z > 0.7, "{up}");
        let body_up = orientation_enu_flu([0.0, 0.0, 1.0]) * Vector3::z();
        assert_relative_eq!(body_up, Vector3::z(), epsilon = 1e-12);
        // Left (FLU +y) of a vehicle heading north is west (ENU −x).
        let left = orientation_enu_flu([0.0, 0.0, 0.0]) * Vector3::y();
        assert_relative_eq!(left, Vector3::new(-1.0, 0.0, 0.0), epsilon = 1e-12);
    }

    #[test]
    fn positions_swap_north_east_and_negate_depth() {
        assert_eq!(position_enu([45.0, 5.0, 7.0]), [5.0, 45.0, -7.0]);
        let eta = Vector3::new(1.0, -2.0, 3.0);
        let c = ned_to_enu() * eta;
        assert_eq!(position_enu(eta.into()), [c.x, c.y, c.z]);
    }

    #[test]
    fn zeta_along_a_descending_helix_tangent() {
        // Heading east and descending at 45°: ψ = π/2, θ = −π/4.
        let z = zeta_along(Vector3::new(0.0, 1.0, 1.0));
        assert_relative_eq!(z[1], -FRAC_PI_4, epsilon = 1e-12);
        assert_relative_eq!(z[2], FRAC_PI_2, epsilon = 1e-12);
        assert_eq!(zeta_along(Vector3::zeros()), [0.0; 3]);
    }
}
