//! Every gain and design constant of the control law (Section 3).

use super::Range;
use crate::controller_model::{CompensationConfig, ControllerModelConfig};
use serde::{Deserialize, Serialize};

/// Performance functions μ_i(t) = (μ_i,0 − μ_i,∞) e^{−g_i t} + μ_i,∞ and the funnel
/// constants of eq. (4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PerformanceConfig {
    /// δ1,i ∈ (0, 1].
    #[schemars(extend("x-range" = Range::FRACTION))]
    pub delta_1: [f64; 3],
    /// δ2,i ∈ (0, 1].
    #[schemars(extend("x-range" = Range::FRACTION))]
    pub delta_2: [f64; 3],
    /// g_i > 0, 1/s.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    #[schemars(extend("x-unit" = "1/s"))]
    pub g: [f64; 3],
    /// μ_i,0, m, > μ_i,∞.
    #[schemars(extend("x-unit" = "m"))]
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub mu_0: [f64; 3],
    /// μ_i,∞, m, with μ_i,0 > μ_i,∞ > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    #[schemars(extend("x-unit" = "m"))]
    pub mu_inf: [f64; 3],
}

impl PerformanceConfig {
    /// Section 4's values.
    pub fn paper() -> Self {
        Self {
            delta_1: [0.75, 0.7, 0.7],
            delta_2: [1.0, 0.7, 0.7],
            g: [1.1, 1.05, 1.0],
            mu_0: [30.0, 10.0, 10.0],
            mu_inf: [2.0, 1.0, 1.0],
        }
    }
}

/// Adaptive laws (19)-(20).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AdaptationConfig {
    /// ς_{f,l}, learning rate of every RBF weight (Section 4 prints it as "ζ_{f,l} = 30").
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub varsigma: f64,
    /// ι, learning rate of ε̂.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub iota: f64,
    /// σ1, leakage of Ŵ.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub sigma_1: f64,
    /// σ2, leakage of ε̂.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub sigma_2: f64,
    /// Ŵ_f(0), every weight (default 0).
    #[serde(default)]
    #[schemars(extend("x-range" = Range::FINITE))]
    pub w_hat_0: f64,
    /// ε̂(0) (default 0).
    #[serde(default)]
    #[schemars(extend("x-range" = Range::FINITE))]
    pub epsilon_hat_0: f64,
}

/// Which signals feed the RBF networks (NOTES.md, "The RBF networks").
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum RbfInput {
    /// The paper's x̄ = [ωᵀ, ζᵀ]ᵀ, literally (ψ grows without bound on a helix).
    Paper,
    /// x̄ = [ωᵀ, wrap(φ), θ, wrap(ψ)]ᵀ with roll and yaw wrapped to (−π, π] (the vehicle
    /// may roll over, and ψ grows without bound on a helix).
    #[default]
    WrappedAngles,
    /// x̄ = [ϖᵀ, wrap(φ), θ]ᵀ: all six velocities (drag depends on u, v, w) and roll, pitch.
    VelocityAttitude,
}

impl RbfConfig {
    /// The allowed node count n.
    pub const NODES: Range = Range::closed(1.0, 4096.0);
}

impl RbfInput {
    /// Length of the input vector x̄.
    pub fn dim(self) -> usize {
        match self {
            RbfInput::Paper | RbfInput::WrappedAngles => 6,
            RbfInput::VelocityAttitude => 8,
        }
    }
}

/// The Gaussian RBF networks of (14): one network per force component f = 1..6, each with
/// n nodes Ω_{f,l}(x̄) = exp(−‖x̄ − c_l‖² / b²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RbfConfig {
    /// The input vector x̄.
    #[serde(default)]
    pub input: RbfInput,
    /// Nodes n per network.
    #[schemars(extend("x-range" = RbfConfig::NODES))]
    pub nodes: usize,
    /// Centres c_l lie evenly on the diagonal of the input space, every component from
    /// `centre_min` to `centre_max`.
    #[schemars(extend("x-range" = Range::FINITE))]
    pub centre_min: f64,
    /// See `centre_min`.
    #[schemars(extend("x-range" = Range::FINITE))]
    pub centre_max: f64,
    /// Width b > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub width: f64,
}

/// How the auxiliary signals β start (NOTES.md, "Initial conditions").
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum BetaInit {
    /// β(0) = \[v, w, p\](0), so Γ2,2..4(0) = 0.
    #[default]
    MatchVelocity,
    /// β(0) = 0.
    Zero,
}

/// How ϱ of ρ = [ϱ, 0, 0] in (3) moves with the funnel.
///
/// At Γ1 = 0 the law holds R1⁻¹Φ = ρ: the vehicle settles on the error whose transform is ϱ
/// along its heading, s ≈ ϱ μ / (1/δ1 + 1/δ2), an along-track lag proportional to the funnel's
/// width. While the funnel shrinks at rate g the vehicle must close that lag at about g times
/// it, on top of the reference's speed: at start-up, with μ five times μ∞, the law first brakes
/// to fall behind and then has to catch up.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum VarrhoSchedule {
    /// `"constant"` (the paper, default): ϱ(t) = `varrho_m`.
    #[default]
    Constant,
    /// `"funnel"`: ϱ(t) = `varrho_m` · m(t), m(t) = ½ (μ∞,1/μ1(t) + μ∞,2/μ2(t)), so that the
    /// lag stays at its final size while the funnel shrinks; ϱ̇ enters the virtual control (10)
    /// so that (11) still holds. At μ = μ∞ the law is the paper's.
    Funnel,
}

impl VarrhoSchedule {
    /// True for the paper's constant ϱ.
    pub fn is_constant(&self) -> bool {
        *self == VarrhoSchedule::Constant
    }
}

/// How the controller's own states (ᾱ, β, Ŵ, ε̂) advance (NOTES.md, "Controller time").
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerUpdate {
    /// Forward Euler once per sample, like a digital controller that only sees samples.
    #[default]
    Sampled,
}

/// Every gain and design constant of Section 3 (values of Section 4 in `paper.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// γ1 = diag[γ1,1, γ1,2, γ1,3] of (10), > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub gamma_1: [f64; 3],
    /// γ2 = diag[γ2,1 … γ2,6] of (17)-(18), > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub gamma_2: [f64; 6],
    /// ξ, time constant of the DSC filters (8), s.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub xi_s: f64,
    /// ϱ, radius of the error surface in (3), m; non-zero (det N = H11 ϱ²).
    #[schemars(extend("x-range" = Range::NONZERO))]
    pub varrho_m: f64,
    /// How ϱ moves with the funnel (default `"constant"`, the paper).
    #[serde(default, skip_serializing_if = "VarrhoSchedule::is_constant")]
    #[schemars(extend("default" = VarrhoSchedule::default()))]
    pub varrho_schedule: VarrhoSchedule,
    /// ϑ of the tanh terms, > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub vartheta: f64,
    /// κ1 of (16)-(17), > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub kappa_1: f64,
    /// κ2 of (16)-(17), > 0.
    #[schemars(extend("x-range" = Range::POSITIVE))]
    pub kappa_2: f64,
    /// Performance functions and funnel.
    pub performance: PerformanceConfig,
    /// Adaptive laws.
    pub adaptation: AdaptationConfig,
    /// RBF networks.
    pub rbf: RbfConfig,
    /// β(0).
    #[serde(default)]
    pub beta_init: BetaInit,
    /// Controller-state update.
    #[serde(default)]
    pub update: ControllerUpdate,
    /// `[controller.model]`: the controller's model of the vehicle, for the predictor and
    /// the law's M (default: the plant's `[vehicle]`).
    #[serde(default, skip_serializing_if = "ControllerModelConfig::is_default")]
    pub model: ControllerModelConfig,
    /// `[controller.compensation]`: `kind = "none"` (the paper, default) or `"predictor"`.
    #[serde(default, skip_serializing_if = "CompensationConfig::is_default")]
    pub compensation: CompensationConfig,
}
