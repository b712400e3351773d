//! Why the plant could not be built or advanced.

use murmur_common::{Actuation, SimTime};

/// Every failure of the plant core. The plant never panics and never continues on a
/// non-finite value: it stops and returns one of these.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// Some vehicle parameters are NaN or infinite.
    #[error("vehicle parameters are not finite: {}", fields.join(", "))]
    NonFiniteParams {
        /// Names of the offending [`murmur_common::params::VehicleParams`] fields.
        fields: Vec<String>,
    },
    /// The plant's inertia (M of eq. (2), or M_RB alone) has no inverse.
    #[error("the plant mass matrix is singular")]
    SingularMassMatrix,
    /// The fixed integration step is zero.
    #[error("the plant integration step must be positive, got {step}")]
    ZeroStep {
        /// The step that was given.
        step: SimTime,
    },
    /// The initial state has a NaN or infinite component.
    #[error("the initial plant state is not finite: {state:?}")]
    NonFiniteInitialState {
        /// The state that was given.
        state: murmur_common::VehicleState,
    },
    /// `advance_to` was asked to go back in time.
    #[error("cannot advance the plant from {time} back to {t_end}")]
    TimeReversed {
        /// The plant's current time.
        time: SimTime,
        /// The requested end time.
        t_end: SimTime,
    },
    /// `t_end − time` is not a whole number of fixed steps.
    #[error(
        "cannot advance the plant from {time} to {t_end}: the interval ({} ns) is not an \
         integer multiple of the plant step {step} ({} ns)",
        t_end.as_nanos().saturating_sub(time.as_nanos()),
        step.as_nanos()
    )]
    NotMultipleOfStep {
        /// The plant's current time.
        time: SimTime,
        /// The requested end time.
        t_end: SimTime,
        /// The fixed integration step.
        step: SimTime,
    },
    /// The actuation τ has a NaN or infinite component.
    #[error("the actuation applied at {time} is not finite: {tau:?}")]
    NonFiniteActuation {
        /// The plant's time when the actuation was applied.
        time: SimTime,
        /// The offending actuation.
        tau: Actuation,
    },
    /// A setting of the onboard estimator (`[sensor.estimator]`) is out of range.
    #[error("sensor.estimator: {message}")]
    Estimator {
        /// What is wrong, with the allowed range.
        message: String,
    },
    /// The plan tracker (`[controller.compensation.tracking]`) cannot be built or run.
    #[error("controller.compensation.tracking: {message}")]
    Tracker {
        /// What is wrong.
        message: String,
    },
    /// Integration produced a NaN or infinite state (e.g. divergence, or θ = ±π/2 where
    /// R2 of eq. (1) is singular). The plant keeps the last finite state.
    #[error("the plant state became non-finite at {time} (last finite state at {last_finite})")]
    NonFiniteState {
        /// The end of the step that produced the non-finite state.
        time: SimTime,
        /// The time of the last finite state, which the plant keeps.
        last_finite: SimTime,
    },
}
