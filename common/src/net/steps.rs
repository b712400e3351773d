//! The loop of a fleet node started for one vehicle (`murmur-plant --fleet-vehicle K`,
//! `murmur-controller --fleet-vehicle K`): the station steps it with one Zenoh query per
//! round on its queryable, and it answers each.
//!
//! [`serve_steps`] declares the queryable, answers the station's probe (a query without a
//! payload) with an empty reply, refuses to the asker a step that does not decode, and
//! hands every other step to the node, which says what to answer ([`Answer`]). After the
//! last answer it closes the session, which sends what its queues hold (the last answers
//! carry the node's rows) before the process ends.

use super::args::NodeArgs;
use super::error::{zenoh_err, NetError};
use crate::config::Scenario;
use crate::keys::{Keys, Role};
use crate::wire::{self, WireMessage};
use std::path::PathBuf;
use std::time::Duration;
use zenoh::Wait;

/// What a fleet node (`murmur-plant` or `murmur-controller` with `--fleet-vehicle K`)
/// starts from.
pub struct FleetNode {
    /// Vehicle K's own scenario, with its place in the cycle
    /// ([`Scenario::fleet_member`] of the fleet's).
    pub member: Scenario,
    /// Its output folder, created.
    pub out: PathBuf,
    /// The run's keys.
    pub keys: Keys,
    /// Its Zenoh session ([`fleet_zenoh_config`](super::fleet_zenoh_config)).
    pub session: zenoh::Session,
}

/// Loads the scenario of `args`, takes vehicle `vehicle`'s member of it, creates the
/// output folder of `role` and opens the session: every fleet node's first steps.
///
/// # Errors
/// Loading the scenario, a vehicle that is not the fleet's
/// ([`NetError::FleetMember`]), the folder, the run id, or Zenoh.
pub fn open_fleet_node(args: &NodeArgs, role: Role, vehicle: usize) -> Result<FleetNode, NetError> {
    let loaded = super::load_scenario(args)?;
    let out = args.out_dir(role);
    std::fs::create_dir_all(&out).map_err(|source| NetError::Io {
        path: format!("creating the output folder {}", out.display()),
        source,
    })?;
    // The fleet's scenario (started by hand): this vehicle's own, as the station derives
    // it; a member's own scenario is taken as it is.
    let member = loaded
        .scenario
        .fleet_member(vehicle)
        .map_err(|e| NetError::FleetMember {
            vehicle,
            reason: e.to_string(),
        })?;
    let keys = Keys::new(args.run_id.as_str())?;
    let session = zenoh::open(super::fleet_zenoh_config(args)?)
        .wait()
        .map_err(zenoh_err("opening the Zenoh session"))?;
    Ok(FleetNode {
        member,
        out,
        keys,
        session,
    })
}

/// What a node answers to one step.
#[derive(Debug)]
pub enum Answer {
    /// These bytes; more steps follow.
    Reply(Vec<u8>),
    /// These bytes, and the node ends.
    Last(Vec<u8>),
    /// No answer: the node ends, its peer lost, for this reason.
    Lost(String),
}

/// How [`serve_steps`] ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Served {
    /// After an [`Answer::Last`].
    Complete,
    /// The station lost: no step within the timeout, or an [`Answer::Lost`].
    Lost(String),
}

/// Serves the steps of type `M` asked on `key` until the node's last answer, or until no
/// step comes within `timeout` (module docs).
pub fn serve_steps<M: WireMessage, E: From<NetError>>(
    session: &zenoh::Session,
    key: &str,
    timeout: Duration,
    mut on_step: impl FnMut(M) -> Result<Answer, E>,
) -> Result<Served, E> {
    let queryable = session
        .declare_queryable(key)
        .wait()
        .map_err(zenoh_err(format!("declaring the queryable {key}")))?;
    loop {
        let Ok(Some(query)) = queryable.recv_timeout(timeout) else {
            return Ok(Served::Lost(format!(
                "the station did not step within {} s",
                timeout.as_secs_f64()
            )));
        };
        let bytes = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        if bytes.is_empty() {
            query
                .reply(key, Vec::<u8>::new())
                .wait()
                .map_err(zenoh_err("answering the station's probe"))?;
            continue;
        }
        let step: M = match wire::decode(&bytes) {
            Ok(s) => s,
            Err(e) => {
                // The station's bug or someone else's bytes: say so to the asker.
                let _ = query.reply_err(e.to_string()).wait();
                continue;
            }
        };
        let (bytes, last) = match on_step(step)? {
            Answer::Reply(b) => (b, false),
            Answer::Last(b) => (b, true),
            Answer::Lost(why) => return Ok(Served::Lost(why)),
        };
        query
            .reply(key, bytes)
            .wait()
            .map_err(zenoh_err("answering the station's step"))?;
        if last {
            drop(query);
            let _ = session.close().wait();
            return Ok(Served::Complete);
        }
    }
}

/// The part of `rows` a last step asks for, from row `rows_from` on: its first row, the
/// total, and at most [`wire::FLEET_ROWS_PER_ANSWER`] rows; and whether the step is the
/// station's goodbye (`rows_from = u64::MAX`: every part has arrived).
pub fn rows_part<R: Clone>(rows: &[R], rows_from: u64) -> (u64, u64, Vec<R>, bool) {
    let from = usize::try_from(rows_from)
        .unwrap_or(usize::MAX)
        .min(rows.len());
    let to = from
        .saturating_add(wire::FLEET_ROWS_PER_ANSWER)
        .min(rows.len());
    (
        from as u64,
        rows.len() as u64,
        rows[from..to].to_vec(),
        rows_from == u64::MAX,
    )
}

/// The answer to a last step from row `rows_from` on ([`rows_part`]): `part(first row,
/// total rows, rows)` encoded, the node's last answer if the step is the goodbye.
pub fn rows_answer<R: Clone, M: WireMessage>(
    rows: &[R],
    rows_from: u64,
    part: impl FnOnce(u64, u64, Vec<R>) -> M,
) -> Result<Answer, NetError> {
    let (first_row, total_rows, rows, bye) = rows_part(rows, rows_from);
    let bytes = wire::encode(&part(first_row, total_rows, rows))?;
    Ok(if bye {
        Answer::Last(bytes)
    } else {
        Answer::Reply(bytes)
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn rows_come_in_parts_and_the_goodbye_is_past_them() {
        let rows: Vec<u32> = (0..450).collect();
        let (first, total, part, bye) = rows_part(&rows, 400);
        assert_eq!((first, total, part.len(), bye), (400, 450, 50, false));
        let (_, _, part, _) = rows_part(&rows, 0);
        assert_eq!(part.len(), wire::FLEET_ROWS_PER_ANSWER);
        let (first, _, part, bye) = rows_part(&rows, u64::MAX);
        assert_eq!((first, part.len(), bye), (450, 0, true));
    }
}
