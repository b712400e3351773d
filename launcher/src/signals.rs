//! Ctrl-C and SIGTERM in the launcher.
//!
//! [`install`] (called once by `murmur`'s `main`) replaces the default action of SIGINT,
//! SIGTERM and SIGHUP, which would kill the launcher and leave its node processes
//! running. The first signal sets a flag ([`interrupted`]) that every long loop of the
//! launcher checks:
//!
//! - the networked runner ([`crate::network::run`]) forwards the signal to its two nodes
//!   (which stop at the current sample and write their partial outputs), waits for them
//!   at most [`crate::network::INTERRUPT_GRACE`], and assembles what they wrote;
//! - the in-process runner ([`crate::inprocess::run`]) stops at the current round;
//! - the job pool of `sweep`, `frontier` and `bandwidth`
//!   ([`crate::experiments::pool`]) stops handing out jobs and records no result that
//!   finishes after the signal.
//!
//! The second signal ends everything at once: the nodes still registered
//! ([`register_child`]) get SIGKILL and the launcher exits with 128 + the first
//! signal's number. (A node also stops by itself when the launcher dies, even by
//! SIGKILL: `--watch-parent`.)
//!
//! The nodes are started in their own process group, so a Ctrl-C on the terminal
//! reaches only the launcher, and each node gets the signal exactly once, forwarded.

use murmur_common::net::Interrupt;
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Mutex, Once};

/// 0: no signal yet; else the first signal, as [`code`].
static FIRST: AtomicU8 = AtomicU8::new(0);

/// The node processes to kill on a second signal.
static CHILDREN: Mutex<BTreeSet<u32>> = Mutex::new(BTreeSet::new());

static INSTALL: Once = Once::new();

fn code(i: Interrupt) -> u8 {
    match i {
        Interrupt::Int => 1,
        Interrupt::Term => 2,
        Interrupt::Hangup | Interrupt::ParentGone(_) => 3,
    }
}

fn decode(c: u8) -> Option<Interrupt> {
    match c {
        1 => Some(Interrupt::Int),
        2 => Some(Interrupt::Term),
        3 => Some(Interrupt::Hangup),
        _ => None,
    }
}

/// The first signal received, if any.
pub fn interrupted() -> Option<Interrupt> {
    decode(FIRST.load(Ordering::SeqCst))
}

/// Records `i` as if its signal had arrived (the first one wins). What the signal
/// thread does on the first signal.
pub fn raise(i: Interrupt) {
    let _ = FIRST.compare_exchange(0, code(i), Ordering::SeqCst, Ordering::SeqCst);
}

/// Adds a node process to those killed by a second signal.
pub fn register_child(pid: u32) {
    if let Ok(mut c) = CHILDREN.lock() {
        c.insert(pid);
    }
}

/// Removes a node process (it has been reaped).
pub fn unregister_child(pid: u32) {
    if let Ok(mut c) = CHILDREN.lock() {
        c.remove(&pid);
    }
}

/// Sends the signal of `i` (SIGINT, SIGTERM or SIGHUP) to process `pid`.
pub fn forward(pid: u32, i: Interrupt) -> std::io::Result<()> {
    use rustix::process::{kill_process, Pid, Signal};
    let sig = match i {
        Interrupt::Int => Signal::INT,
        Interrupt::Term => Signal::TERM,
        Interrupt::Hangup | Interrupt::ParentGone(_) => Signal::HUP,
    };
    let pid = i32::try_from(pid)
        .ok()
        .and_then(Pid::from_raw)
        .ok_or_else(|| std::io::Error::other(format!("not a process id: {pid}")))?;
    kill_process(pid, sig)?;
    Ok(())
}

/// The second signal: SIGKILL every registered node, then exit.
fn force_exit(first: Interrupt) -> ! {
    let pids: Vec<u32> = CHILDREN
        .lock()
        .map(|c| c.iter().copied().collect())
        .unwrap_or_default();
    for pid in pids {
        if let Some(p) = i32::try_from(pid)
            .ok()
            .and_then(rustix::process::Pid::from_raw)
        {
            let _ = rustix::process::kill_process(p, rustix::process::Signal::KILL);
        }
    }
    eprintln!("\nmurmur: second signal: stopped at once");
    std::process::exit(i32::from(first.exit_code()))
}

/// Installs the handlers (once; later calls do nothing) on a thread of their own.
pub fn install() -> std::io::Result<()> {
    let mut result = Ok(());
    INSTALL.call_once(|| result = spawn_listener());
    result
}

fn spawn_listener() -> std::io::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    // Registered here, before the thread starts, so no signal slips through.
    let (mut int, mut term, mut hup) = rt.block_on(async {
        Ok::<_, std::io::Error>((
            signal(SignalKind::interrupt())?,
            signal(SignalKind::terminate())?,
            signal(SignalKind::hangup())?,
        ))
    })?;
    std::thread::Builder::new()
        .name("murmur-signals".into())
        .spawn(move || {
            rt.block_on(async move {
                loop {
                    let i = tokio::select! {
                        _ = int.recv() => Interrupt::Int,
                        _ = term.recv() => Interrupt::Term,
                        _ = hup.recv() => Interrupt::Hangup,
                    };
                    match interrupted() {
                        None => {
                            raise(i);
                            eprintln!(
                                "\nmurmur: {i}: stopping at the current sample and writing what exists (again to stop at once)"
                            );
                        }
                        Some(first) => force_exit(first),
                    }
                }
            })
        })?;
    Ok(())
}
