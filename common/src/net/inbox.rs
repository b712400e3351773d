//! The queue between a node's Zenoh subscriber callbacks and its loop.
//!
//! One ordered queue of everything the callbacks receive (link frames, sync messages,
//! liveliness changes), so the node sees them in the order Zenoh delivered them. What
//! differs from a plain channel is when the node is woken: a sync message or a
//! liveliness change always wakes it, but a link frame only when the node is waiting
//! for frames ([`Inbox::set_want_frames`]). On the lockstep protocol's normal path a
//! round's frames arrive before the sync message that announces them, so the node is
//! woken once per round, by the sync message, and finds the frames queued before it;
//! waking it for each frame first would cost a wake-up and a park of its thread for
//! nothing (the frame alone lets it do nothing). A frame that arrives after its
//! announcement (or alone) still wakes a node that waits for it.

use super::session::Raw;
use std::collections::VecDeque;
use std::sync::{Mutex, MutexGuard, PoisonError};
use tokio::sync::Notify;

#[derive(Debug, Default)]
struct State {
    queue: VecDeque<Raw>,
    want_frames: bool,
}

/// The callbacks' queue (see the module docs). Shared between the callbacks (which
/// [`push`](Inbox::push)) and the node's task (which [`recv`](Inbox::recv)s).
#[derive(Debug, Default)]
pub(crate) struct Inbox {
    state: Mutex<State>,
    notify: Notify,
}

impl Inbox {
    fn lock(&self) -> MutexGuard<'_, State> {
        // The lock guards plain data that no panic leaves half-updated: a poisoned
        // lock's contents are still valid.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Queues `raw`; wakes the node unless it is a link frame the node is not waiting for.
    pub(crate) fn push(&self, raw: Raw) {
        let wake = {
            let mut s = self.lock();
            let wake = !matches!(raw, Raw::Link(_)) || s.want_frames;
            s.queue.push_back(raw);
            wake
        };
        if wake {
            self.notify.notify_one();
        }
    }

    /// Whether a link frame alone should wake the node: set it while the node has been
    /// told of frames it does not hold yet.
    pub(crate) fn set_want_frames(&self, want: bool) {
        self.lock().want_frames = want;
    }

    /// The next queued message, if one is queued.
    pub(crate) fn try_recv(&self) -> Option<Raw> {
        self.lock().queue.pop_front()
    }

    /// The next queued message, waiting for one if the queue is empty. Cancel-safe: a
    /// message is taken from the queue only when it is returned.
    pub(crate) async fn recv(&self) -> Raw {
        loop {
            if let Some(raw) = self.try_recv() {
                return raw;
            }
            // A wake-up given before this wait starts is kept (Notify's permit), so a
            // message queued after the check above is not missed.
            self.notify.notified().await;
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Duration;

    fn rt() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
    }

    fn tag(r: &Raw) -> String {
        match r {
            Raw::Link(b) => format!("link {}", b.len()),
            Raw::Sync(b) => format!("sync {}", b.len()),
            Raw::Alive(up) => format!("alive {up}"),
        }
    }

    #[test]
    fn keeps_the_order_and_wakes_on_sync_but_not_on_an_unwanted_frame() {
        rt().block_on(async {
            let inbox = Arc::new(Inbox::default());
            inbox.push(Raw::Link(vec![1u8]));
            // Only a frame queued: no wake-up, but a receiver that looks finds it.
            assert_eq!(tag(&inbox.recv().await), "link 1");
            let waiter = {
                let inbox = inbox.clone();
                tokio::spawn(async move {
                    let a = tag(&inbox.recv().await);
                    let b = tag(&inbox.recv().await);
                    (a, b)
                })
            };
            tokio::task::yield_now().await;
            inbox.push(Raw::Link(vec![1u8, 2]));
            // The frame alone does not wake the waiting receiver...
            tokio::time::sleep(Duration::from_millis(20)).await;
            assert!(!waiter.is_finished());
            // ... the sync message does, and the frame comes first.
            inbox.push(Raw::Sync(vec![0u8; 3]));
            let (a, b) = tokio::time::timeout(Duration::from_secs(5), waiter)
                .await
                .unwrap()
                .unwrap();
            assert_eq!((a.as_str(), b.as_str()), ("link 2", "sync 3"));
        });
    }

    #[test]
    fn a_wanted_frame_wakes_the_receiver() {
        rt().block_on(async {
            let inbox = Arc::new(Inbox::default());
            inbox.set_want_frames(true);
            let waiter = {
                let inbox = inbox.clone();
                tokio::spawn(async move { tag(&inbox.recv().await) })
            };
            tokio::task::yield_now().await;
            inbox.push(Raw::Link(vec![9u8; 4]));
            let got = tokio::time::timeout(Duration::from_secs(5), waiter)
                .await
                .unwrap()
                .unwrap();
            assert_eq!(got, "link 4");
            inbox.push(Raw::Alive(false));
            assert_eq!(tag(&inbox.recv().await), "alive false");
        });
    }
}
