//! An exact memo of the predictor's sample steps: the predictor integrates the same sample
//! from the same state, under the same command and the same θ̂, several times per TDMA
//! cycle, and each repeat costs five RK4 steps of the model (twenty evaluations of the
//! vector field). Typical repeats:
//! - the observer ([`crate::predictor::Predictor::observe`]) predicts the previous report
//!   forward with the commands the vehicle applied; when the packet planned from that
//!   report arrived, those are the commands the packet's own prediction already stepped,
//!   from the same state under the same θ̂;
//! - with a matched model the measurement equals the prediction bit for bit, so the next
//!   packet's prediction from the new report up to its first command retraces the previous
//!   packet's plan;
//! - a trial packet the trigger holds back leaves its prediction to the next slot.
//!
//! One sample step x⁺ = Φ(x, q, τ, θ̂) (the actuator command from the positions q, then the
//! RK4 steps of [`crate::predictor`]) depends on the state, the held positions, the command
//! and the estimate only, never on t. The memo is keyed by the **bits** of all of them
//! (`f64::to_bits`: −0 and +0, or two NaNs, are never confused), so a hit returns exactly
//! the x⁺ and actuator output that integrating again would give: the predictor's results
//! are bit for bit those without the memo (tested in `crate::predictor`).
//!
//! It keeps two generations of at most [`GENERATION`] entries each (the newest insertions
//! and the generation before them), so its memory is bounded whatever the mission length.

use crate::predictor::{Disturbance, PredictedState};
use murmur_common::state::{Actuation, VehicleState};
use murmur_plant::actuators::ActuatorOutput;
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

/// Entries per generation: a TDMA cycle of the acoustic scenarios inserts about 2 000
/// (a packet's prediction and plan), and a repeat looks up to about one cycle back.
pub const GENERATION: usize = 4096;

/// Words of a key: state (12), positions (6), command (3), θ̂ (9 + the coefficients).
const WORDS: usize = 30 + crate::predictor::MAX_COEFFICIENTS;
// The key below writes the four coefficient words out.
const _: () = assert!(crate::predictor::MAX_COEFFICIENTS == 4);

/// The bits of (x, q, τ, θ̂) of one sample step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepKey([u64; WORDS]);

impl Hash for StepKey {
    fn hash<H: Hasher>(&self, state: &mut H) {
        // Word by word (the derived array hash hands the hasher 240 bytes at once).
        for w in self.0 {
            state.write_u64(w);
        }
    }
}

impl StepKey {
    /// The key of stepping `s` with `tau` under `d`.
    pub fn new(s: &PredictedState, tau: &Actuation, d: &Disturbance) -> Self {
        let (q, x) = (&s.positions, &s.x);
        let (e, z, w) = (&x.eta, &x.zeta, &x.varpi);
        let (c, f, k) = (&d.current_ned, &d.force, &d.coefficients);
        // Written out: an iterator chain over the nalgebra vectors cost ten times as much.
        let v = [
            e[0],
            e[1],
            e[2],
            z[0],
            z[1],
            z[2],
            w[0],
            w[1],
            w[2],
            w[3],
            w[4],
            w[5],
            q.x_n,
            q.m_nm,
            q.n_nm,
            q.n_rad_s,
            q.delta_s_rad,
            q.delta_r_rad,
            tau.tau_x_n,
            tau.tau_m_nm,
            tau.tau_n_nm,
            c[0],
            c[1],
            c[2],
            f[0],
            f[1],
            f[2],
            f[3],
            f[4],
            f[5],
            k[0],
            k[1],
            k[2],
            k[3],
        ];
        Self(v.map(f64::to_bits))
    }
}

/// What a sample step produced: the state after it and the actuator output over it.
pub type StepValue = (VehicleState, ActuatorOutput);

/// FxHash (rustc-hash): the keys are already well-mixed bit patterns, and
/// the standard SipHash would cost a sizeable fraction of what a hit saves.
type Map = HashMap<StepKey, StepValue, rustc_hash::FxBuildHasher>;

/// The two generations.
#[derive(Debug, Default)]
struct Generations {
    current: Map,
    previous: Map,
}

/// The memo, shared by a predictor and its clones (a trial packet planned on a clone of
/// the controller fills the memo of the one it came from: entries are exact, so sharing
/// them cannot change a result).
#[derive(Debug, Clone, Default)]
pub struct StepMemo(Arc<Mutex<Generations>>);

impl StepMemo {
    /// The stored step for `key`, if any.
    pub fn get(&self, key: &StepKey) -> Option<StepValue> {
        let g = self.0.lock().ok()?;
        g.current.get(key).or_else(|| g.previous.get(key)).copied()
    }

    /// Store a step (the oldest generation is dropped when the newest is full).
    pub fn insert(&self, key: StepKey, value: StepValue) {
        // A poisoned lock only means another holder panicked: skip memoising.
        let Ok(mut g) = self.0.lock() else {
            return;
        };
        if g.current.len() >= GENERATION {
            // The oldest generation's table is reused for the newest: its pages stay
            // mapped (a fresh table of this size is a fresh mmap, faulted in anew).
            let Generations { current, previous } = &mut *g;
            std::mem::swap(current, previous);
            current.clear();
        }
        g.current.insert(key, value);
    }

    /// Entries held (both generations).
    pub fn len(&self) -> usize {
        self.0
            .lock()
            .map(|g| g.current.len() + g.previous.len())
            .unwrap_or(0)
    }

    /// True if nothing is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use murmur_plant::actuators::ActuatorState;

    fn state(u: f64) -> PredictedState {
        let mut x = VehicleState::rest();
        x.varpi[0] = u;
        PredictedState {
            t: murmur_common::SimTime::ZERO,
            x,
            positions: ActuatorState::default(),
        }
    }

    fn value(u: f64) -> StepValue {
        let out = ActuatorOutput {
            state: ActuatorState::default(),
            saturated: Default::default(),
            achieved: Actuation::default(),
        };
        (state(u).x, out)
    }

    #[test]
    fn keys_tell_signed_zeros_apart_and_generations_are_bounded() {
        let d = Disturbance::default();
        let tau = Actuation::default();
        let a = StepKey::new(&state(0.0), &tau, &d);
        let b = StepKey::new(&state(-0.0), &tau, &d);
        assert_ne!(a, b);
        let memo = StepMemo::default();
        memo.insert(a, value(1.0));
        assert_eq!(memo.get(&a), Some(value(1.0)));
        assert_eq!(memo.get(&b), None);
        // A clone shares the entries.
        let c = memo.clone();
        c.insert(b, value(2.0));
        assert_eq!(memo.get(&b), Some(value(2.0)));
        for k in 0..3 * GENERATION {
            memo.insert(StepKey::new(&state(k as f64 + 10.0), &tau, &d), value(0.0));
        }
        assert!(memo.len() <= 2 * GENERATION);
        assert_eq!(memo.get(&a), None);
    }
}
