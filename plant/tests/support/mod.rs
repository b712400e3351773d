//! Helpers shared by the integration tests.

#![allow(dead_code)]

use murmur_common::params::VehicleParams;
use murmur_plant::{Dynamics, ForceModel};
use nalgebra::Vector6;
use proptest::prelude::*;

/// The full model with Prestero's default parameters.
pub fn full() -> Dynamics {
    Dynamics::new(&VehicleParams::prestero()).unwrap()
}

/// Only the rigid body: M_RB and −C_RB(ϖ)ϖ, nothing hydrodynamic or hydrostatic.
pub fn rigid_body_only(params: &VehicleParams) -> Dynamics {
    let model = ForceModel {
        rigid_body_coriolis: true,
        hydrostatics: false,
        hydrodynamics: false,
        added_mass: false,
    };
    Dynamics::with_model(params, model).unwrap()
}

/// Prestero's parameters with a generic CG and CB offset and W ≠ B, so that every
/// lever-arm term of the model is exercised.
pub fn offset_params() -> VehicleParams {
    VehicleParams {
        x_g: 0.013,
        y_g: -0.007,
        z_g: 0.0196,
        x_b: -0.011,
        y_b: 0.004,
        z_b: -0.003,
        buoyancy_n: 306.0,
        ..VehicleParams::prestero()
    }
}

/// A proptest strategy for a body velocity ϖ with every component in ±`bound`.
pub fn varpi_strategy(bound: f64) -> impl Strategy<Value = Vector6<f64>> {
    proptest::array::uniform6(-bound..bound).prop_map(Vector6::from)
}
