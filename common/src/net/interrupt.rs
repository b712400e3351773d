//! What stops a node from outside its protocol: SIGINT, SIGTERM, SIGHUP, or the death of
//! the process that started it.
//!
//! [`Watch`] resolves to the first of them. Its signal handlers are installed when it is
//! made (so the default action, dying on the spot, no longer applies: the node stops at
//! the current sample and writes its partial outputs), and it is polled in the node's
//! `tokio::select!` next to the Zenoh subscriber and the peer timeout. With
//! `--watch-parent PID` it also resolves once PID is no longer the node's parent: on
//! Linux at once (`PR_SET_PDEATHSIG` delivers SIGHUP when the parent dies), and
//! everywhere within [`PARENT_POLL`] (the parent pid is polled, which also covers a
//! parent that died before the node asked for the death signal). With a watched parent
//! any SIGHUP counts as its death, and later ones are not a second signal.

use std::time::Duration;

/// How often the parent's pid is checked with `--watch-parent`.
pub const PARENT_POLL: Duration = Duration::from_millis(200);

/// Why a node was told to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Interrupt {
    /// SIGINT (Ctrl-C): exit code 130.
    #[error("interrupted (SIGINT)")]
    Int,
    /// SIGTERM: exit code 143.
    #[error("terminated (SIGTERM)")]
    Term,
    /// SIGHUP, the terminal went away: exit code 129.
    #[error("hung up (SIGHUP)")]
    Hangup,
    /// The process given with `--watch-parent` is no longer the parent: exit code 129.
    #[error("the parent process (pid {0}) is gone")]
    ParentGone(u32),
}

impl Interrupt {
    /// The process exit code: 128 + the signal's number (SIGHUP's for a lost parent).
    pub fn exit_code(self) -> u8 {
        match self {
            Interrupt::Int => 130,
            Interrupt::Term => 143,
            Interrupt::Hangup | Interrupt::ParentGone(_) => 129,
        }
    }
}

/// Whether `pid` is still this process's parent.
fn parent_is(pid: u32) -> bool {
    #[cfg(unix)]
    {
        std::os::unix::process::parent_id() == pid
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// The signals and the parent a node watches. Make it inside the node's Tokio runtime.
#[derive(Debug)]
pub struct Watch {
    #[cfg(unix)]
    int: tokio::signal::unix::Signal,
    #[cfg(unix)]
    term: tokio::signal::unix::Signal,
    #[cfg(unix)]
    hup: tokio::signal::unix::Signal,
    parent: Option<u32>,
    poll: tokio::time::Interval,
}

impl Watch {
    /// Installs the handlers of SIGINT, SIGTERM and SIGHUP, and with `parent` asks for
    /// SIGHUP at the parent's death (Linux).
    pub fn new(parent: Option<u32>) -> std::io::Result<Self> {
        #[cfg(unix)]
        use tokio::signal::unix::{signal, SignalKind};
        #[cfg(unix)]
        let (int, term, hup) = (
            signal(SignalKind::interrupt())?,
            signal(SignalKind::terminate())?,
            signal(SignalKind::hangup())?,
        );
        #[cfg(any(target_os = "linux", target_os = "android"))]
        if parent.is_some() {
            rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::HUP))?;
        }
        let mut poll = tokio::time::interval(PARENT_POLL);
        poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        Ok(Self {
            #[cfg(unix)]
            int,
            #[cfg(unix)]
            term,
            #[cfg(unix)]
            hup,
            parent,
            poll,
        })
    }

    /// The parent is watched and gone.
    fn parent_gone(&self) -> Option<Interrupt> {
        self.parent
            .filter(|p| !parent_is(*p))
            .map(Interrupt::ParentGone)
    }

    /// Resolves at the next signal after `first`: a second Ctrl-C, say. The parent is no
    /// longer watched, and after [`Interrupt::ParentGone`] the SIGHUP that the parent's
    /// death also delivers is not a second signal.
    pub async fn next_after(&mut self, first: Interrupt) -> Interrupt {
        self.parent = None;
        loop {
            let i = self.next().await;
            if !(matches!(first, Interrupt::ParentGone(_)) && i == Interrupt::Hangup) {
                return i;
            }
        }
    }

    /// Resolves at the next signal, or when the watched parent is gone. Cancel-safe: a
    /// signal is never lost by dropping this future.
    pub async fn next(&mut self) -> Interrupt {
        if let Some(i) = self.parent_gone() {
            return i;
        }
        let watching = self.parent.is_some();
        loop {
            #[cfg(unix)]
            tokio::select! {
                _ = self.int.recv() => return Interrupt::Int,
                _ = self.term.recv() => return Interrupt::Term,
                // With a watched parent, SIGHUP is its death signal. It comes when the
                // thread that started this node ends, possibly before the parent's other
                // threads (the parent pid then still looks the same), so it is not
                // checked against the pid.
                _ = self.hup.recv() => return match self.parent {
                    Some(p) => Interrupt::ParentGone(p),
                    None => Interrupt::Hangup,
                },
                _ = self.poll.tick(), if watching => {
                    if let Some(i) = self.parent_gone() {
                        return i;
                    }
                }
            }
            #[cfg(not(unix))]
            tokio::select! {
                _ = tokio::signal::ctrl_c() => return Interrupt::Int,
                _ = self.poll.tick(), if watching => {
                    if let Some(i) = self.parent_gone() {
                        return i;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_are_128_plus_the_signal() {
        assert_eq!(Interrupt::Int.exit_code(), 130);
        assert_eq!(Interrupt::Term.exit_code(), 143);
        assert_eq!(Interrupt::Hangup.exit_code(), 129);
        assert_eq!(Interrupt::ParentGone(1).exit_code(), 129);
        assert_eq!(
            Interrupt::ParentGone(77).to_string(),
            "the parent process (pid 77) is gone"
        );
    }

    #[test]
    fn a_parent_that_is_not_ours_is_gone_at_once() {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            // Not asking for the death signal here: the test harness is our parent.
            let mut w = Watch::new(None).unwrap();
            w.parent = Some(u32::MAX);
            let got = tokio::time::timeout(Duration::from_secs(10), w.next())
                .await
                .unwrap();
            assert_eq!(got, Interrupt::ParentGone(u32::MAX));
            // Our real parent is there: nothing resolves.
            w.parent = Some(std::os::unix::process::parent_id());
            let r = tokio::time::timeout(3 * PARENT_POLL, w.next()).await;
            assert!(r.is_err(), "{r:?}");
        });
    }
}
