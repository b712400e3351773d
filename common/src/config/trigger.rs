//! The event-triggering rule of the actuator link (eqs. (15)-(16) and alternatives).

use super::Range;
use serde::{Deserialize, Serialize};

/// The event-triggering rule, selected in the scenario. S_τ = τ̌ − τ is the gap between the
/// control the law computes now and the one last sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TriggerRule {
    /// The paper's mixed rule (16): send when ‖S_τ‖ ≥ κ1‖e‖ + κ2, with the controller's κ1, κ2.
    Paper,
    /// Time-triggered: send every `every` samples (1 = every sample).
    TimeTriggered {
        /// Send period in samples, ≥ 1.
        #[serde(default = "one")]
        #[schemars(extend("x-range" = Range::AT_LEAST_ONE))]
        every: u32,
    },
    /// Fixed threshold: send when ‖S_τ‖ ≥ m.
    FixedThreshold {
        /// Threshold m > 0 (N and N m mixed, as in (16)).
        #[schemars(extend("x-range" = Range::POSITIVE))]
        #[schemars(extend("x-unit" = "N and N m mixed"))]
        m: f64,
    },
    /// Relative threshold (Xing et al. 2017, the paper's ref. \[29\]): send when
    /// ‖S_τ‖ ≥ δ‖τ‖ + m, with τ the value last sent.
    RelativeThreshold {
        /// δ ∈ (0, 1).
        #[schemars(extend("x-range" = Range::OPEN_UNIT))]
        delta: f64,
        /// m > 0.
        #[schemars(extend("x-range" = Range::POSITIVE))]
        #[schemars(extend("x-unit" = "N and N m mixed"))]
        m: f64,
    },
    /// Per-axis send-on-delta: send when |τ̌_i − τ_i| ≥ Δ_i on any axis i.
    SendOnDelta {
        /// [Δ_X (N), Δ_M (N m), Δ_N (N m)], each > 0.
        #[schemars(extend("x-range" = Range::POSITIVE))]
        #[schemars(extend("x-unit" = "N, N m, N m"))]
        delta: [f64; 3],
    },
}

fn one() -> u32 {
    1
}

/// The trigger: its rule, and whether t = 0 always sends (NOTES.md, "The first transmission").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TriggerConfig {
    /// The rule.
    pub rule: TriggerRule,
    /// Send τ̌(0) at t = 0 whatever the rule says (default true). If false, the plant
    /// applies τ = 0 until the rule first fires.
    #[serde(default = "yes")]
    pub send_at_start: bool,
}

fn yes() -> bool {
    true
}

impl Default for TriggerConfig {
    fn default() -> Self {
        Self {
            rule: TriggerRule::Paper,
            send_at_start: true,
        }
    }
}
