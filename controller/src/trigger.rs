//! Event triggering, eqs. (15)-(16): a new τ is sent only when the rule fires, and the
//! plant holds the last τ received in between.
//!
//! Rules are an enum, so new rules are added here without touching the control law.

use murmur_common::config::{TriggerConfig, TriggerRule};
use nalgebra::Vector3;

/// What a rule sees at one sample.
#[derive(Debug, Clone, Copy)]
pub struct TriggerInput<'a> {
    /// Sample index k (t = k T_s).
    pub sample: u64,
    /// τ̌(t), the control computed now.
    pub tau_check: &'a Vector3<f64>,
    /// τ(t), the value last sent (zero before the first send).
    pub tau_sent: &'a Vector3<f64>,
    /// e = [Γ2,1, Γ2,5, Γ2,6].
    pub e: &'a Vector3<f64>,
}

/// A triggering rule with its parameters.
#[derive(Debug, Clone, PartialEq)]
pub enum Trigger {
    /// Eq. (16): fire when ‖S_τ‖ ≥ κ1 ‖e‖ + κ2 with S_τ = τ̌ − τ.
    Paper {
        /// κ1 > 0.
        kappa_1: f64,
        /// κ2 > 0.
        kappa_2: f64,
    },
    /// Send every `every` samples.
    TimeTriggered {
        /// Period in samples (≥ 1).
        every: u64,
    },
    /// Fire when ‖S_τ‖ ≥ m.
    FixedThreshold {
        /// m > 0.
        m: f64,
    },
    /// Xing et al. (2017): fire when ‖S_τ‖ ≥ δ‖τ‖ + m, τ the value last sent.
    RelativeThreshold {
        /// δ ∈ (0, 1).
        delta: f64,
        /// m > 0.
        m: f64,
    },
    /// Fire when |τ̌_i − τ_i| ≥ Δ_i on any axis.
    SendOnDelta {
        /// Δ per axis.
        delta: Vector3<f64>,
    },
}

impl Trigger {
    /// From the scenario; the paper rule takes κ1, κ2 of the control law.
    pub fn new(cfg: &TriggerConfig, kappa_1: f64, kappa_2: f64) -> Self {
        match cfg.rule {
            TriggerRule::Paper => Trigger::Paper { kappa_1, kappa_2 },
            TriggerRule::TimeTriggered { every } => Trigger::TimeTriggered {
                every: u64::from(every.max(1)),
            },
            TriggerRule::FixedThreshold { m } => Trigger::FixedThreshold { m },
            TriggerRule::RelativeThreshold { delta, m } => Trigger::RelativeThreshold { delta, m },
            TriggerRule::SendOnDelta { delta } => Trigger::SendOnDelta {
                delta: Vector3::from(delta),
            },
        }
    }

    /// True if a new τ is to be sent at this sample.
    pub fn fires(&self, x: &TriggerInput<'_>) -> bool {
        match *self {
            Trigger::Paper { kappa_1, kappa_2 } => {
                let s_tau = x.tau_check - x.tau_sent;
                s_tau.norm() >= kappa_1 * x.e.norm() + kappa_2
            }
            Trigger::TimeTriggered { every } => murmur_common::trigger::periodic(x.sample, every),
            Trigger::FixedThreshold { m } => (x.tau_check - x.tau_sent).norm() >= m,
            Trigger::RelativeThreshold { delta, m } => {
                (x.tau_check - x.tau_sent).norm() >= delta * x.tau_sent.norm() + m
            }
            Trigger::SendOnDelta { delta } => murmur_common::trigger::delta_exceeded(
                x.tau_check.as_slice(),
                x.tau_sent.as_slice(),
                delta.as_slice(),
            ),
        }
    }

    /// A short name for reports.
    pub fn name(&self) -> String {
        match self {
            Trigger::Paper { .. } => "paper".into(),
            Trigger::TimeTriggered { every: 1 } => "time-triggered".into(),
            Trigger::TimeTriggered { every } => format!("time-triggered/{every}"),
            Trigger::FixedThreshold { m } => format!("fixed-threshold(m={m})"),
            Trigger::RelativeThreshold { delta, m } => {
                format!("relative-threshold(delta={delta},m={m})")
            }
            Trigger::SendOnDelta { delta } => {
                format!("send-on-delta({},{},{})", delta[0], delta[1], delta[2])
            }
        }
    }
}

/// Eq. (15): the held value τ(t) = τ̌(t_j) and the trigger that updates it.
#[derive(Debug, Clone, PartialEq)]
pub struct EventGate {
    trigger: Trigger,
    send_at_start: bool,
    tau_sent: Vector3<f64>,
    events: u64,
}

impl EventGate {
    /// A gate that has sent nothing yet (τ = 0).
    pub fn new(trigger: Trigger, send_at_start: bool) -> Self {
        Self {
            trigger,
            send_at_start,
            tau_sent: Vector3::zeros(),
            events: 0,
        }
    }

    /// Decide at sample `sample`; on an event the held value becomes τ̌. Returns
    /// `Some(τ̌)` when a new value is to be transmitted.
    pub fn step(
        &mut self,
        sample: u64,
        tau_check: &Vector3<f64>,
        e: &Vector3<f64>,
    ) -> Option<Vector3<f64>> {
        let first = self.events == 0 && sample == 0 && self.send_at_start;
        let input = TriggerInput {
            sample,
            tau_check,
            tau_sent: &self.tau_sent,
            e,
        };
        if first || self.trigger.fires(&input) {
            self.tau_sent = *tau_check;
            self.events += 1;
            Some(*tau_check)
        } else {
            None
        }
    }

    /// τ(t), the last value sent.
    pub fn tau_sent(&self) -> &Vector3<f64> {
        &self.tau_sent
    }

    /// Events so far.
    pub fn events(&self) -> u64 {
        self.events
    }

    /// The rule.
    pub fn trigger(&self) -> &Trigger {
        &self.trigger
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The paper rule fires exactly when ‖S_τ‖ ≥ κ1‖e‖ + κ2, and holds τ otherwise.
        #[test]
        fn paper_rule_fires_exactly_at_threshold(
            tau in prop::array::uniform3(-50.0..50.0f64),
            e in prop::array::uniform3(-0.5..0.5f64),
            k1 in 0.1..200.0f64,
            k2 in 0.1..5.0f64,
        ) {
            let mut gate = EventGate::new(Trigger::Paper { kappa_1: k1, kappa_2: k2 }, false);
            let (tau, e) = (Vector3::from(tau), Vector3::from(e));
            let expect = tau.norm() >= k1 * e.norm() + k2;
            let sent = gate.step(1, &tau, &e);
            prop_assert_eq!(sent.is_some(), expect);
            if expect {
                prop_assert_eq!(*gate.tau_sent(), tau);
            } else {
                prop_assert_eq!(*gate.tau_sent(), Vector3::zeros());
            }
        }
    }

    #[test]
    fn paper_rule_boundary_cases() {
        let t = Trigger::Paper {
            kappa_1: 100.0,
            kappa_2: 1.0,
        };
        let e = Vector3::new(0.01, 0.0, 0.0); // threshold 2
        let sent = Vector3::zeros();
        let just = Vector3::new(2.0, 0.0, 0.0);
        let below = Vector3::new(1.999, 0.0, 0.0);
        let mk = |tc| TriggerInput {
            sample: 3,
            tau_check: tc,
            tau_sent: &sent,
            e: &e,
        };
        assert!(t.fires(&mk(&just)));
        assert!(!t.fires(&mk(&below)));
    }

    #[test]
    fn held_value_persists_between_events() {
        let mut gate = EventGate::new(
            Trigger::Paper {
                kappa_1: 0.0,
                kappa_2: 1.0,
            },
            true,
        );
        let e = Vector3::zeros();
        assert!(
            gate.step(0, &Vector3::new(0.1, 0.0, 0.0), &e).is_some(),
            "t=0 always sends"
        );
        assert!(gate.step(1, &Vector3::new(0.5, 0.0, 0.0), &e).is_none());
        assert_eq!(*gate.tau_sent(), Vector3::new(0.1, 0.0, 0.0));
        assert!(gate.step(2, &Vector3::new(1.2, 0.0, 0.0), &e).is_some());
        assert_eq!(*gate.tau_sent(), Vector3::new(1.2, 0.0, 0.0));
        assert_eq!(gate.events(), 2);
    }

    /// Whether `t` fires for τ̌ = `tc`, last sent `sent` and error `e`.
    fn check(t: &Trigger, tc: [f64; 3], sent: [f64; 3], e: [f64; 3]) -> bool {
        let (tc, sent, e) = (Vector3::from(tc), Vector3::from(sent), Vector3::from(e));
        t.fires(&TriggerInput {
            sample: 1,
            tau_check: &tc,
            tau_sent: &sent,
            e: &e,
        })
    }

    #[test]
    fn fixed_threshold_fires_at_m() {
        let t = Trigger::FixedThreshold { m: 5.0 };
        // ‖S_τ‖ = 5 fires, whatever e is; just below does not.
        assert!(check(&t, [1.0, 3.0, 4.0], [1.0, 0.0, 0.0], [10.0; 3]));
        assert!(!check(&t, [1.0, 3.0, 3.99], [1.0, 0.0, 0.0], [10.0; 3]));
    }

    #[test]
    fn relative_threshold_scales_with_the_sent_value() {
        let t = Trigger::RelativeThreshold { delta: 0.5, m: 1.0 };
        // Sent 10: threshold 0.5·10 + 1 = 6.
        assert!(check(&t, [16.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0; 3]));
        assert!(!check(&t, [15.9, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0; 3]));
        // From zero the threshold is m alone.
        assert!(check(&t, [1.0, 0.0, 0.0], [0.0; 3], [0.0; 3]));
        assert!(!check(&t, [0.99, 0.0, 0.0], [0.0; 3], [0.0; 3]));
    }

    #[test]
    fn send_on_delta_fires_on_any_axis() {
        let t = Trigger::SendOnDelta {
            delta: Vector3::new(10.0, 1.0, 1.0),
        };
        assert!(!check(&t, [9.9, 0.9, -0.9], [0.0; 3], [0.0; 3]));
        assert!(check(&t, [0.0, 0.0, -1.0], [0.0; 3], [0.0; 3]));
        assert!(check(&t, [-10.0, 0.0, 0.0], [0.0; 3], [0.0; 3]));
    }

    #[test]
    fn time_triggered_sends_every_sample() {
        let mut gate = EventGate::new(Trigger::TimeTriggered { every: 1 }, false);
        let e = Vector3::zeros();
        let tau = Vector3::new(1.0, 2.0, 3.0);
        for k in 0..1000 {
            assert!(gate.step(k, &tau, &e).is_some());
        }
        assert_eq!(gate.events(), 1000);
        let mut gate = EventGate::new(Trigger::TimeTriggered { every: 4 }, false);
        let sends = (0..100)
            .filter(|&k| gate.step(k, &tau, &e).is_some())
            .count();
        assert_eq!(sends, 25);
    }
}
