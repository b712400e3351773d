//! Running independent jobs on a fixed number of threads.
//!
//! Jobs are whole simulation runs (tens of milliseconds each), so a shared counter
//! handing out job indices to `std::thread::scope` workers balances the load, and one
//! consumer (the calling thread) receives every result over a channel in completion
//! order. That single consumer is what lets the sweep append each finished run to its
//! CSV file at once, without locking, so no external thread-pool crate is needed.
//!
//! After a signal ([`crate::signals`]) the pool stops handing out jobs, and no result
//! that reaches the consumer after the signal is handed to the sink: a run cut short by
//! the interrupt is never recorded as a result (a sweep then resumes it), and the pool
//! returns an error saying so.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// The default number of jobs: the machine's available parallelism (1 if unknown).
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Parse `--jobs`: a whole number ≥ 1.
pub fn parse_jobs(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("must be a whole number ≥ 1, got {text:?}")),
    }
}

/// Run `work` on every job on up to `threads` threads, handing each result to `sink` on
/// the calling thread as soon as it is ready (completion order, not job order).
///
/// The first error, from `work` or from `sink`, stops the hand-out of new jobs; runs
/// already started finish, their results are dropped, and that error is returned. A
/// signal does the same (see the module docs).
pub fn run_jobs<J, R, W, S>(jobs: &[J], threads: usize, work: W, sink: S) -> anyhow::Result<()>
where
    J: Sync,
    R: Send,
    W: Fn(&J) -> anyhow::Result<R> + Sync,
    S: FnMut(&J, R) -> anyhow::Result<()>,
{
    run_jobs_until(jobs, threads, work, sink, || {
        crate::signals::interrupted().map(|i| i.to_string())
    })
}

/// [`run_jobs`], stopping as soon as `stop` says why (`Some(reason)`): no job is handed
/// out and no result handed to `sink` after that, and the error names the reason and
/// the results dropped.
pub fn run_jobs_until<J, R, W, S, X>(
    jobs: &[J],
    threads: usize,
    work: W,
    mut sink: S,
    stop_why: X,
) -> anyhow::Result<()>
where
    J: Sync,
    R: Send,
    W: Fn(&J) -> anyhow::Result<R> + Sync,
    S: FnMut(&J, R) -> anyhow::Result<()>,
    X: Fn() -> Option<String> + Sync,
{
    if jobs.is_empty() {
        return Ok(());
    }
    let threads = threads.clamp(1, jobs.len());
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<(usize, anyhow::Result<R>)>();
        for _ in 0..threads {
            let tx = tx.clone();
            let (next, stop, work, stop_why) = (&next, &stop, &work, &stop_why);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) && stop_why().is_none() {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let result = work(job);
                    if tx.send((i, result)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut first_err = None;
        let mut dropped = 0usize;
        for (i, result) in rx {
            if first_err.is_some() {
                dropped += 1;
                continue;
            }
            // Checked after the result arrived: a run that saw the signal and stopped
            // short is never handed to the sink, nor is the error it may have become.
            if stop_why().is_some() {
                stop.store(true, Ordering::Relaxed);
                dropped += 1;
                continue;
            }
            let handled = match (result, jobs.get(i)) {
                (Ok(r), Some(job)) => sink(job, r),
                (Err(e), _) => Err(e),
                (Ok(_), None) => Err(anyhow::anyhow!("internal: job index {i} out of range")),
            };
            if let Err(e) = handled {
                stop.store(true, Ordering::Relaxed);
                first_err = Some(e);
            }
        }
        if let Some(why) = stop_why() {
            let left = jobs
                .len()
                .saturating_sub(next.load(Ordering::Relaxed).min(jobs.len()));
            anyhow::bail!(
                "{why}: {dropped} run(s) in progress were not recorded, {left} not started"
            );
        }
        first_err.map_or(Ok(()), Err)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_job_once_on_several_threads() {
        let jobs: Vec<u64> = (0..100).collect();
        let mut seen = Vec::new();
        run_jobs(
            &jobs,
            4,
            |j| Ok(j * 2),
            |j, r| {
                assert_eq!(r, j * 2);
                seen.push(*j);
                Ok(())
            },
        )
        .unwrap();
        seen.sort_unstable();
        assert_eq!(seen, jobs);
    }

    #[test]
    fn first_error_is_returned_and_stops_the_rest() {
        let jobs: Vec<u64> = (0..1000).collect();
        let mut handled = 0;
        let e = run_jobs(
            &jobs,
            2,
            |j| {
                std::thread::sleep(std::time::Duration::from_millis(1));
                if *j == 3 {
                    anyhow::bail!("job 3 failed")
                }
                Ok(*j)
            },
            |_, _| {
                handled += 1;
                Ok(())
            },
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "job 3 failed");
        assert!(handled < 1000);
        let e = run_jobs(&jobs, 2, |j| Ok(*j), |_, _| anyhow::bail!("disk full")).unwrap_err();
        assert_eq!(e.to_string(), "disk full");
    }

    #[test]
    fn a_stop_hands_out_no_more_jobs_and_records_no_result_after_it() {
        use std::sync::atomic::AtomicBool;
        let jobs: Vec<u64> = (0..1000).collect();
        let stopped = AtomicBool::new(false);
        let mut recorded = Vec::new();
        let e = run_jobs_until(
            &jobs,
            2,
            |j| {
                std::thread::sleep(std::time::Duration::from_millis(2));
                if *j == 10 {
                    // As a signal would: mid-run, while other jobs are in flight.
                    stopped.store(true, Ordering::SeqCst);
                }
                Ok(*j)
            },
            |j, _| {
                recorded.push(*j);
                Ok(())
            },
            || {
                stopped
                    .load(Ordering::SeqCst)
                    .then(|| "interrupted (SIGINT)".to_string())
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("interrupted (SIGINT): "), "{e}");
        assert!(
            e.contains("not recorded") && e.contains("not started"),
            "{e}"
        );
        assert!(
            !recorded.contains(&10),
            "the job that saw the stop is not recorded"
        );
        assert!(
            recorded.len() < 20,
            "no jobs handed out after the stop: {recorded:?}"
        );
        // Without a stop, everything is recorded.
        let mut all = 0;
        run_jobs_until(
            &jobs[..50],
            2,
            |j| Ok(*j),
            |_, _| {
                all += 1;
                Ok(())
            },
            || None,
        )
        .unwrap();
        assert_eq!(all, 50);
    }
}
