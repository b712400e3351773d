//! Per-packet loss draws.

use super::config::{stationary_bad, LossModel};
use super::link::LossCause;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The loss process of one link: a model plus, for Gilbert–Elliott, its current state.
#[derive(Debug, Clone)]
pub(crate) enum LossProcess {
    /// Nothing is lost and nothing is drawn.
    None,
    /// Independent loss with probability `p`.
    Bernoulli { p: f64 },
    /// Two-state Markov chain.
    GilbertElliott {
        p_gb: f64,
        p_bg: f64,
        loss_good: f64,
        loss_bad: f64,
        bad: bool,
    },
}

impl LossProcess {
    /// Builds the process; a Gilbert–Elliott chain draws its first state from the
    /// stationary distribution (one draw from `rng`).
    pub(crate) fn new(model: &LossModel, rng: &mut ChaCha8Rng) -> Self {
        match *model {
            LossModel::None => LossProcess::None,
            LossModel::Bernoulli { p } => LossProcess::Bernoulli { p },
            LossModel::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
            } => {
                let bad = rng.random::<f64>() < stationary_bad(p_gb, p_bg);
                LossProcess::GilbertElliott {
                    p_gb,
                    p_bg,
                    loss_good,
                    loss_bad,
                    bad,
                }
            }
        }
    }

    /// Whether this process never loses anything (and so never draws).
    pub(crate) fn is_none(&self) -> bool {
        matches!(self, LossProcess::None)
    }

    /// Draws the fate of one packet: `Some(cause)` if it is lost. Gilbert–Elliott draws
    /// the loss in the current state, then steps the chain once.
    #[inline]
    pub(crate) fn packet(&mut self, rng: &mut ChaCha8Rng) -> Option<LossCause> {
        match self {
            LossProcess::None => None,
            LossProcess::Bernoulli { p } => {
                (rng.random::<f64>() < *p).then_some(LossCause::Bernoulli)
            }
            LossProcess::GilbertElliott {
                p_gb,
                p_bg,
                loss_good,
                loss_bad,
                bad,
            } => {
                let (p_loss, cause) = if *bad {
                    (*loss_bad, LossCause::BadState)
                } else {
                    (*loss_good, LossCause::GoodState)
                };
                let lost = rng.random::<f64>() < p_loss;
                let p_move = if *bad { *p_bg } else { *p_gb };
                if rng.random::<f64>() < p_move {
                    *bad = !*bad;
                }
                lost.then_some(cause)
            }
        }
    }
}
