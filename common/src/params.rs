//! REMUS 100 vehicle parameters (Prestero 2001, the paper's ref. \[35\]).
//!
//! The body origin is the centre of buoyancy (CB); the centre of gravity (CG) is given
//! relative to it. All values are SI. Field names follow the hydrodynamic-derivative
//! notation: `x_uu` is X_{u|u|}, `x_udot` is X_{u̇}, `y_ur` is Y_{ur}, and so on.
//!
//! Where public transcriptions of Prestero's tables disagree, the default is the first
//! value of `../shared/paper/remus100-prestero.md` and [`VehicleParams::alternative`]
//! selects the other one (see [`ParamSet`]).

use nalgebra::{Matrix3, Matrix6};
use serde::{Deserialize, Serialize};

/// Standard gravity used to derive the mass from the weight, m/s².
pub const GRAVITY_M_S2: f64 = 9.81;

/// Which transcription of Prestero's tables a parameter set starts from.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum ParamSet {
    /// The first value of every row of the parameter table (neutrally buoyant, W = B = 299 N).
    #[default]
    Prestero,
    /// The alternative values: B = 306 N (measured), Y_{v|v|} = −131, K_{p|p|} = −0.130,
    /// K_{ṗ} = −7.04e−2 (thesis appendix).
    PresteroAlternative,
}

/// Every coefficient of Prestero's REMUS 100 model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // each field is documented by its name and the table in the module docs
pub struct VehicleParams {
    /// Weight W, N.
    pub weight_n: f64,
    /// Buoyancy B, N.
    pub buoyancy_n: f64,
    /// CG relative to the CB, m.
    pub x_g: f64,
    pub y_g: f64,
    pub z_g: f64,
    /// CB relative to the body origin, m (the origin is the CB, so zero by default).
    pub x_b: f64,
    pub y_b: f64,
    pub z_b: f64,
    /// Moments of inertia about the body origin, kg m².
    pub i_xx: f64,
    pub i_yy: f64,
    pub i_zz: f64,
    // Axial and cross-flow drag.
    pub x_uu: f64,
    pub y_vv: f64,
    pub z_ww: f64,
    pub y_rr: f64,
    pub z_qq: f64,
    pub m_ww: f64,
    pub n_vv: f64,
    pub m_qq: f64,
    pub n_rr: f64,
    pub k_pp: f64,
    // Body and fin lift, Munk moment.
    pub y_uv: f64,
    pub z_uw: f64,
    pub m_uw: f64,
    pub n_uv: f64,
    // Added mass.
    pub x_udot: f64,
    pub y_vdot: f64,
    pub z_wdot: f64,
    pub y_rdot: f64,
    pub z_qdot: f64,
    pub m_wdot: f64,
    pub n_vdot: f64,
    pub m_qdot: f64,
    pub n_rdot: f64,
    pub k_pdot: f64,
    // Added-mass cross terms (plus fin lift where Prestero combines them).
    pub x_wq: f64,
    pub x_qq: f64,
    pub x_vr: f64,
    pub x_rr: f64,
    pub y_ur: f64,
    pub y_wp: f64,
    pub y_pq: f64,
    pub z_uq: f64,
    pub z_vp: f64,
    pub z_rp: f64,
    pub m_uq: f64,
    pub m_vp: f64,
    pub m_rp: f64,
    pub n_ur: f64,
    pub n_wp: f64,
    pub n_pq: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self::prestero()
    }
}

impl VehicleParams {
    /// Prestero's table, first values (`remus100-prestero.md`).
    pub fn prestero() -> Self {
        Self {
            weight_n: 299.0,
            buoyancy_n: 299.0,
            x_g: 0.0,
            y_g: 0.0,
            z_g: 0.0196,
            x_b: 0.0,
            y_b: 0.0,
            z_b: 0.0,
            i_xx: 0.177,
            i_yy: 3.45,
            i_zz: 3.45,
            x_uu: -1.62,
            y_vv: -1310.0,
            z_ww: -131.0,
            y_rr: 0.632,
            z_qq: -0.632,
            m_ww: 3.18,
            n_vv: -3.18,
            m_qq: -188.0,
            n_rr: -94.0,
            k_pp: -1.30e-3,
            y_uv: -28.6,
            z_uw: -28.6,
            m_uw: 24.0,
            n_uv: -24.0,
            x_udot: -0.93,
            y_vdot: -35.5,
            z_wdot: -35.5,
            y_rdot: 1.93,
            z_qdot: -1.93,
            m_wdot: -1.93,
            n_vdot: 1.93,
            m_qdot: -4.88,
            n_rdot: -4.88,
            k_pdot: -1.41e-2,
            x_wq: -35.5,
            x_qq: -1.93,
            x_vr: 35.5,
            x_rr: -1.93,
            y_ur: 5.22,
            y_wp: 35.5,
            y_pq: 1.93,
            z_uq: -5.22,
            z_vp: -35.5,
            z_rp: 1.93,
            m_uq: -2.00,
            m_vp: -1.93,
            m_rp: 4.86,
            n_ur: -2.00,
            n_wp: -1.93,
            n_pq: -4.86,
        }
    }

    /// Prestero's table with every alternative value of `remus100-prestero.md`.
    pub fn alternative() -> Self {
        Self {
            buoyancy_n: 306.0,
            y_vv: -131.0,
            k_pp: -0.130,
            k_pdot: -7.04e-2,
            ..Self::prestero()
        }
    }

    /// The parameter set named by `set`.
    pub fn from_set(set: ParamSet) -> Self {
        match set {
            ParamSet::Prestero => Self::prestero(),
            ParamSet::PresteroAlternative => Self::alternative(),
        }
    }

    /// Mass m = W / g, kg.
    pub fn mass_kg(&self) -> f64 {
        self.weight_n / GRAVITY_M_S2
    }

    /// Rigid-body mass matrix M1 of Appendix A (origin at the CB, CG offset r_g).
    pub fn rigid_body_mass_matrix(&self) -> Matrix6<f64> {
        let m = self.mass_kg();
        let (xg, yg, zg) = (self.x_g, self.y_g, self.z_g);
        #[rustfmt::skip]
        let m1 = Matrix6::new(
            m,        0.0,      0.0,      0.0,      m * zg,   -m * yg,
            0.0,      m,        0.0,      -m * zg,  0.0,      m * xg,
            0.0,      0.0,      m,        m * yg,   -m * xg,  0.0,
            0.0,      -m * zg,  m * yg,   self.i_xx, 0.0,     0.0,
            m * zg,   0.0,      -m * xg,  0.0,      self.i_yy, 0.0,
            -m * yg,  m * xg,   0.0,      0.0,      0.0,      self.i_zz,
        );
        m1
    }

    /// Added-mass matrix M2: −X_u̇, −Y_v̇, −Z_ẇ, −K_ṗ, −M_q̇, −N_ṙ on the diagonal and the
    /// couplings −Y_ṙ, −Z_q̇, −M_ẇ, −N_v̇.
    pub fn added_mass_matrix(&self) -> Matrix6<f64> {
        let mut m2 = Matrix6::zeros();
        m2[(0, 0)] = -self.x_udot;
        m2[(1, 1)] = -self.y_vdot;
        m2[(1, 5)] = -self.y_rdot;
        m2[(2, 2)] = -self.z_wdot;
        m2[(2, 4)] = -self.z_qdot;
        m2[(3, 3)] = -self.k_pdot;
        m2[(4, 2)] = -self.m_wdot;
        m2[(4, 4)] = -self.m_qdot;
        m2[(5, 1)] = -self.n_vdot;
        m2[(5, 5)] = -self.n_rdot;
        m2
    }

    /// Eq. (2): total inertia M = M1 + M2. The controller knows this matrix and nothing
    /// else about the plant.
    pub fn mass_matrix(&self) -> Matrix6<f64> {
        self.rigid_body_mass_matrix() + self.added_mass_matrix()
    }

    /// M̄1 = M[(v,w,p) rows, (u,q,r) columns], used by the auxiliary signals (18).
    pub fn m_bar_1(&self) -> Matrix3<f64> {
        select(&self.mass_matrix(), [1, 2, 3], [0, 4, 5])
    }

    /// M̄2 = M[(v,w,p) rows, (v,w,p) columns], used by the auxiliary signals (18).
    pub fn m_bar_2(&self) -> Matrix3<f64> {
        select(&self.mass_matrix(), [1, 2, 3], [1, 2, 3])
    }

    /// The names of every coefficient (the fields, as the TOML tables spell them).
    pub fn names() -> Vec<String> {
        match toml::Value::try_from(Self::prestero()) {
            Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
            _ => Vec::new(),
        }
    }

    /// The value of coefficient `name`, or `None` if there is no such field.
    pub fn get(&self, name: &str) -> Option<f64> {
        match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t.get(name).and_then(toml::Value::as_float),
            _ => None,
        }
    }

    /// This table with each `(name, value)` of `values` put in.
    ///
    /// # Errors
    /// [`ParamError::UnknownName`] naming the first name that is not a field.
    pub fn with_values<'a>(
        &self,
        values: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<Self, ParamError> {
        let mut table = match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t,
            Ok(_) => return Err(ParamError::Table("not a table".into())),
            Err(e) => return Err(ParamError::Table(e.to_string())),
        };
        for (k, v) in values {
            if !table.contains_key(k) {
                return Err(ParamError::UnknownName(k.to_string()));
            }
            table.insert(k.to_string(), toml::Value::Float(v));
        }
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ParamError::Table(e.to_string()))
    }

    /// Names of every non-finite field, for validation.
    pub fn non_finite_fields(&self) -> Vec<String> {
        // Serialising to a TOML table gives the field names without a hand-kept list.
        let mut bad = Vec::new();
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(self) {
            for (k, v) in t {
                if let Some(x) = v.as_float() {
                    if !x.is_finite() {
                        bad.push(k);
                    }
                }
            }
        }
        bad
    }
}

/// Why a parameter table could not be changed ([`VehicleParams::with_values`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The name is not a coefficient of [`VehicleParams`].
    #[error("unknown vehicle parameter `{0}` (see VehicleParams for the names)")]
    UnknownName(String),
    /// The table did not convert (internal).
    #[error("internal: the parameter table did not convert: {0}")]
    Table(String),
}

/// Submatrix of `m` with the given rows and columns.
fn select(m: &Matrix6<f64>, rows: [usize; 3], cols: [usize; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[(rows[i], cols[j])])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let m = VehicleParams::prestero().mass_matrix();
        assert_relative_eq!(m, m.transpose(), epsilon = 1e-12);
        let eig = m.symmetric_eigenvalues();
        assert!(eig.iter().all(|&l| l > 0.0), "eigenvalues {eig}");
    }

    #[test]
    fn m_bar_entries_match_the_paper() {
        let p = VehicleParams::prestero();
        let m = p.mass_kg();
        let mb1 = p.m_bar_1();
        assert_relative_eq!(mb1[(0, 2)], m * p.x_g - p.y_rdot);
        assert_relative_eq!(mb1[(1, 1)], -m * p.x_g - p.z_qdot);
        let mb2 = p.m_bar_2();
        assert_relative_eq!(mb2[(0, 0)], m - p.y_vdot);
        assert_relative_eq!(mb2[(0, 2)], -m * p.z_g);
        assert_relative_eq!(mb2[(2, 2)], p.i_xx - p.k_pdot);
    }

    #[test]
    fn alternative_differs_only_where_the_table_does() {
        let a = VehicleParams::alternative();
        let p = VehicleParams::prestero();
        assert_eq!(a.buoyancy_n, 306.0);
        assert_eq!(a.y_vv, -131.0);
        assert_eq!(a.x_uu, p.x_uu);
    }

    #[test]
    fn coefficients_are_read_and_set_by_name() {
        let p = VehicleParams::prestero();
        assert_eq!(p.get("y_vv"), Some(-1310.0));
        assert_eq!(p.get("nope"), None);
        assert!(VehicleParams::names().contains(&"k_pdot".to_string()));
        assert_eq!(VehicleParams::names().len(), 51);
        let q = p
            .with_values([("y_vv", -131.0), ("buoyancy_n", 306.0)])
            .unwrap();
        assert_eq!((q.y_vv, q.buoyancy_n, q.k_pp), (-131.0, 306.0, p.k_pp));
        assert_eq!(
            p.with_values([("nope", 1.0)]),
            Err(ParamError::UnknownName("nope".into()))
        );
    }

    #[test]
    fn nan_fields_are_named() {
        let p = VehicleParams {
            i_yy: f64::NAN,
            ..VehicleParams::prestero()
        };
        assert_eq!(p.non_finite_fields(), vec!["i_yy".to_string()]);
    }
}
