//! # murmur-plant
//!
//! The plant of the murmur co-simulation: Prestero's (2001) nonlinear 6-DOF model of the
//! REMUS 100 AUV, in the paper's form
//!
//! - eq. (1), kinematics: η̇ = R1(ζ) v, ζ̇ = R2(ζ) ω;
//! - eq. (2), dynamics: M ϖ̇ = C(v,ω) + G(ζ) + τ, with ϖ = [vᵀ, ωᵀ]ᵀ,
//!   M = M1 + M2 (rigid body plus added mass, Appendix A) and the underactuated input
//!   τ = [τX, 0, 0, 0, τM, τN].
//!
//! The body origin is the centre of buoyancy; the CG is offset by r_g. C(v,ω) holds the
//! rigid-body Coriolis/centripetal terms (moved to the right-hand side) and Prestero's
//! hydrodynamic terms: quadratic drag, body and fin lift with the Munk moment, and the
//! added-mass cross terms. G(ζ) is the hydrostatic restoring vector. The fin-angle and
//! propeller terms are not modelled. Frames are NED / body x-forward, z-down, ZYX Euler
//! angles ([`murmur_common::math`]).
//!
//! The core is pure: no I/O, no globals, no wall clock. [`Dynamics`] evaluates the state
//! derivative without heap allocation; [`rk4_step`] takes one fixed RK4 step with τ held;
//! [`PlantSim`] advances on the integer [`murmur_common::SimTime`] clock and stops with a
//! [`PlantError`] rather than continue on a non-finite state.
//!
//! [`ForceModel`] switches terms off, for the energy tests of the rigid-body and drag
//! terms.
//!
//! Issue 8 adds, all off by default so the paper run is unchanged bit for bit:
//! [`actuators`] (propeller and fins with their limits: τ becomes fin angles and rpm),
//! [`current`] (an ocean current acting through the relative velocity), [`vehicle`]
//! ([`PlantSim`] with both) and [`playback`] (the buffer that applies timed commands).
//!
//! ## Model notes
//! - Hydrostatics are derived from r_g × f_g + r_b × f_b with f_g = R1ᵀ[0, 0, W] and
//!   f_b = R1ᵀ[0, 0, −B] (NED); Prestero's printed roll moment has the opposite sign on its
//!   (y_g W − y_b B) term, which is zero for the REMUS 100 ([`Dynamics::hydrostatics`]).
//! - With Prestero's combined coefficients, the straight run at trim speed is open-loop
//!   unstable: the Munk moment in M_uw = 24 kg and N_uv = −24 kg outweighs the fixed-fin
//!   lift, the pitch damping and z_g W (linearised growth rates 0.44 ± 0.16i /s in
//!   pitch/heave and 1.02 /s in yaw/sway at 1.54 m/s). A surge step with the CG offset
//!   therefore ends in a bounded pitch–heave limit cycle about 3.6 % slower than the pure
//!   axial-drag speed; the controller must stabilise pitch and yaw through τM and τN.

pub mod actuators;
pub mod current;
pub mod dynamics;
pub mod endpoint;
pub mod error;
pub mod fleet_node;
pub mod forces;
pub mod integrator;
pub mod node;
pub mod onboard;
pub mod playback;
pub mod sensor;
pub mod tracking;
pub mod trim;
pub mod vehicle;

pub use dynamics::{Dynamics, ForceModel, StateDerivative, VectorField};
pub use error::PlantError;
pub use integrator::{rk4_step, rk4_steps, steps_per_sample, PlantSim};
