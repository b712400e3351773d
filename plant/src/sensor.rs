//! The sensor rule: which samples the vehicle offers to its modem (`[sensor.trigger]`).
//!
//! - `every`: each sample (the paper);
//! - `slot`: once per TDMA cycle, the first sample at or after each sensor slot's start;
//! - `period`: samples 0, n, 2n, …;
//! - `send-on-delta`: the first sample, then any sample whose position, attitude or
//!   velocity differs from the last sample *sent* (offered to the modem) by at least a
//!   per-axis threshold, or, with `max_interval_s`, that comes that long after it.
//!
//! The decisions use [`murmur_common::trigger`], the primitives the actuator triggers use.

use murmur_common::config::SensorTrigger;
use murmur_common::state::VehicleState;
use murmur_common::time::SimTime;
use murmur_common::trigger::{delta_exceeded, periodic};

/// Decides, sample by sample, whether to send. Pure: it sees only what it is given.
#[derive(Debug, Clone)]
pub struct SensorGate {
    rule: SensorTrigger,
    /// The last sample sent: its time and state.
    last: Option<(SimTime, VehicleState)>,
    sent: u64,
    /// The TDMA cycle and where its sensor slot starts (`slot` rule).
    cycle: Option<(SimTime, SimTime)>,
}

impl SensorGate {
    /// A gate for `rule` that has sent nothing yet. `cycle` is the TDMA cycle the `slot`
    /// rule follows and the start of its first sensor slot (without one, `slot` sends
    /// every sample).
    pub fn new(rule: &SensorTrigger, cycle: Option<(SimTime, SimTime)>) -> Self {
        Self {
            rule: rule.clone(),
            last: None,
            sent: 0,
            cycle,
        }
    }

    /// Whether sample `k`, taken at `t` with state `x`, is sent. Call once per sample, in
    /// order.
    pub fn fires(&mut self, k: u64, t: SimTime, x: &VehicleState) -> bool {
        let send = match &self.rule {
            SensorTrigger::Every {} => true,
            SensorTrigger::Slot {} => match self.cycle {
                Some((c, start)) if c > SimTime::ZERO => {
                    // The cycle a time is in, counted from the first sensor slot's start.
                    let index = |t: SimTime| {
                        (t >= start).then(|| (t.as_nanos() - start.as_nanos()) / c.as_nanos())
                    };
                    match (index(t), &self.last) {
                        (None, _) => false,
                        (Some(_), None) => true,
                        (Some(i), Some((t_last, _))) => index(*t_last).is_none_or(|j| i > j),
                    }
                }
                _ => true,
            },
            SensorTrigger::Period { n } => periodic(k, u64::from(*n)),
            SensorTrigger::SendOnDelta {
                position_m,
                attitude_rad,
                velocity,
                max_interval_s,
            } => match &self.last {
                None => true,
                Some((t_last, last)) => {
                    let overdue = max_interval_s.is_some_and(|m| {
                        (t - *t_last).as_secs_f64() >= m - 0.5e-9 // whole ns
                    });
                    overdue
                        || position_m.as_ref().is_some_and(|d| {
                            delta_exceeded(x.eta.as_slice(), last.eta.as_slice(), d)
                        })
                        || attitude_rad.as_ref().is_some_and(|d| {
                            delta_exceeded(x.zeta.as_slice(), last.zeta.as_slice(), d)
                        })
                        || velocity.as_ref().is_some_and(|d| {
                            delta_exceeded(x.varpi.as_slice(), last.varpi.as_slice(), d)
                        })
                }
            },
        };
        if send {
            self.last = Some((t, *x));
            self.sent += 1;
        }
        send
    }

    /// Samples sent so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::{Vector3, Vector6};

    fn at(x: f64, psi: f64, u: f64) -> VehicleState {
        VehicleState {
            eta: Vector3::new(x, 0.0, 0.0),
            zeta: Vector3::new(0.0, 0.0, psi),
            varpi: Vector6::new(u, 0.0, 0.0, 0.0, 0.0, 0.0),
        }
    }

    fn t(k: u64) -> SimTime {
        SimTime::from_millis(5 * k)
    }

    #[test]
    fn slot_sends_the_first_sample_of_each_cycle() {
        let x = at(0.0, 0.0, 0.0);
        let ms = SimTime::from_millis;
        let mut g = SensorGate::new(&SensorTrigger::Slot {}, Some((ms(12), SimTime::ZERO)));
        let sent: Vec<u64> = (0..10).filter(|k| g.fires(*k, t(*k), &x)).collect();
        // Samples every 5 ms, cycles of 12 ms: 0, 15 (first ≥ 12), 25 (≥ 24), 40 (≥ 36).
        assert_eq!(sent, vec![0, 3, 5, 8]);
        // The sensor slot 7 ms into each cycle: nothing before 7, then 10 (≥ 7), 20 (≥ 19),
        // 35 (≥ 31), 45 (≥ 43).
        let mut g = SensorGate::new(&SensorTrigger::Slot {}, Some((ms(12), ms(7))));
        let sent: Vec<u64> = (0..10).filter(|k| g.fires(*k, t(*k), &x)).collect();
        assert_eq!(sent, vec![2, 4, 7, 9]);
    }

    #[test]
    fn every_and_period() {
        let x = at(0.0, 0.0, 0.0);
        let mut g = SensorGate::new(&SensorTrigger::Every {}, None);
        assert!((0..10).all(|k| g.fires(k, t(k), &x)));
        let mut g = SensorGate::new(&SensorTrigger::Period { n: 4 }, None);
        let sent: Vec<u64> = (0..10).filter(|&k| g.fires(k, t(k), &x)).collect();
        assert_eq!(sent, [0, 4, 8]);
        assert_eq!(g.sent(), 3);
    }

    #[test]
    fn send_on_delta_compares_with_the_last_sample_sent() {
        let rule = SensorTrigger::SendOnDelta {
            position_m: Some([1.0; 3]),
            attitude_rad: Some([0.1; 3]),
            velocity: None,
            max_interval_s: None,
        };
        let mut g = SensorGate::new(&rule, None);
        assert!(
            g.fires(0, t(0), &at(0.0, 0.0, 0.0)),
            "the first is always sent"
        );
        assert!(!g.fires(1, t(1), &at(0.6, 0.0, 0.0)));
        // 1.2 m from the last *sent* sample (0.0), not from the previous one (0.6).
        assert!(g.fires(2, t(2), &at(1.2, 0.0, 0.0)));
        assert!(!g.fires(3, t(3), &at(2.1, 0.05, 0.0)));
        assert!(
            g.fires(4, t(4), &at(1.2, -0.1, 0.0)),
            "attitude at its threshold"
        );
        // Velocity has no threshold: it never fires on its own.
        assert!(!g.fires(5, t(5), &at(1.2, -0.1, 100.0)));
    }

    #[test]
    fn send_on_delta_heartbeat() {
        let rule = SensorTrigger::SendOnDelta {
            position_m: Some([10.0; 3]),
            attitude_rad: None,
            velocity: None,
            max_interval_s: Some(0.02),
        };
        let mut g = SensorGate::new(&rule, None);
        let x = at(0.0, 0.0, 0.0);
        let sent: Vec<u64> = (0..10).filter(|&k| g.fires(k, t(k), &x)).collect();
        assert_eq!(sent, [0, 4, 8], "every 20 ms with nothing changing");
    }
}
