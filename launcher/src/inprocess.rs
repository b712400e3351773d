//! The in-process runner: the plant and the controller endpoints composed in one process,
//! exchanging the same messages and progress bounds as the networked co-simulation, so
//! the two give identical traces and channel statistics.
//!
//! [`run`] keeps the whole run in memory (sweeps, benches, tests); [`run_to_folder`]
//! writes it into its folder as it goes, in memory that does not depend on the horizon
//! (`murmur run --in-process`).

use crate::assemble::{finish_summary, Joiner, Run};
use crate::output::{Finished, FolderWriter, OutputError, StreamOptions};
use crate::stream::{merge_link_files, remove_if_exists, LinkFile};
use murmur_common::channel::Outcome;
use murmur_common::config::Scenario;
use murmur_common::cosim::Offer;
use murmur_common::net::Interrupt;
use murmur_common::time::SimTime;
use murmur_common::trace::{merge_link_events, LinkEvent, RunStatus, TraceRow};
use murmur_common::wire::Downlink;
use murmur_controller::endpoint::{ControllerEndpoint, ControllerStop, EndpointError as CtlError};
use murmur_plant::endpoint::{EndpointError as PlantError, PlantEndpoint, PlantStop};
use std::path::Path;

/// Why a run could not start. Failures during a run are not errors: they end the run
/// with a status in its summary, and the trace up to that point is kept.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The plant side could not be built.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The controller side could not be built.
    #[error("controller: {0}")]
    Controller(#[from] CtlError),
    /// The run's folder could not be written ([`run_to_folder`]).
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Run a validated scenario to its horizon, or until the funnel is left or a state
/// diverges, or a signal arrives ([`crate::signals`]): then it stops at the current
/// round and the run's status is `interrupted`.
pub fn run(scenario: &Scenario) -> Result<Run, RunError> {
    let mut plant = PlantEndpoint::new(scenario)?;
    let mut ctl = ControllerEndpoint::new(scenario)?;
    let interrupted = drive(&mut plant, &mut ctl, |_, _| Ok::<(), RunError>(()))?;
    let mut run = finish(scenario, &mut plant, &mut ctl);
    if let Some(i) = interrupted {
        run.summary
            .set_end(RunStatus::Interrupted, Some(format!("murmur: {i}")));
    }
    Ok(run)
}

/// What a round of a streamed run hands to its observer (the live view): the rows joined
/// in this round, from sample `first` on, and the link outcomes decided in it.
#[derive(Debug, Clone, Copy)]
pub struct RoundOut<'a> {
    /// The sample index of `rows[0]`.
    pub first: u64,
    /// Joined rows, final.
    pub rows: &'a [TraceRow],
    /// Sensor-link outcomes, in decision order.
    pub sensor: &'a [Outcome],
    /// Actuator-link outcomes, in decision order.
    pub actuator: &'a [Outcome],
}

/// [`run`], writing the run's folder `dir` as it goes ([`FolderWriter`]): `trace.csv` (every
/// `options.trace_every`-th sample), `links.csv`, `summary.json`, `scenario.toml`,
/// `provenance.json` and `run.mcap`. Memory holds the rows of one round and the link
/// messages still undecided, whatever the horizon. `on_round` sees each round's rows and
/// link outcomes (every sample) and only reads: the run is the same with any observer.
///
/// On a signal the run stops at the current round and everything so far is written,
/// marked `interrupted`. A failed recording is in [`Finished::recording`], after the other
/// files are written.
pub fn run_to_folder(
    scenario: &Scenario,
    dir: &Path,
    options: StreamOptions,
    mut on_round: impl FnMut(RoundOut<'_>),
) -> Result<Finished, RunError> {
    let mut plant = PlantEndpoint::new(scenario)?;
    let mut ctl = ControllerEndpoint::new(scenario)?;
    let mut folder = FolderWriter::create(dir, scenario, &ctl.trigger_name(), options)?;
    let sensor_tmp = dir.join("links.sensor.csv.tmp");
    let actuator_tmp = dir.join("links.actuator.csv.tmp");
    let mut s = Streams {
        sensor: LinkFile::create(&sensor_tmp, "sensor")?,
        actuator: LinkFile::create(&actuator_tmp, "actuator")?,
        joiner: Joiner::default(),
        plant_rows: Vec::new(),
        ctl_rows: Vec::new(),
        joined: Vec::new(),
        sensor_log: Vec::new(),
        actuator_log: Vec::new(),
    };
    let interrupted = drive(&mut plant, &mut ctl, |p, c| {
        s.round(p, c, &mut folder, &mut on_round)
    })?;
    let p = plant.report(None);
    let c = ctl.report(None);
    // Both sides have stopped and closed their links: everything is final now.
    s.round(&mut plant, &mut ctl, &mut folder, &mut on_round)?;
    let Streams {
        sensor, actuator, ..
    } = s;
    sensor.finish()?;
    actuator.finish()?;
    merge_link_files(&sensor_tmp, &actuator_tmp, &dir.join("links.csv"))?;
    remove_if_exists(&sensor_tmp)?;
    remove_if_exists(&actuator_tmp)?;
    let finished = folder.finish(scenario, |b, samples| {
        let mut summary = finish_summary(scenario, b, samples, &p, &c);
        if let Some(i) = interrupted {
            summary.set_end(RunStatus::Interrupted, Some(format!("murmur: {i}")));
        }
        summary
    })?;
    Ok(finished)
}

/// The streams of [`run_to_folder`] and their scratch buffers (reused every round).
struct Streams {
    sensor: LinkFile,
    actuator: LinkFile,
    joiner: Joiner,
    plant_rows: Vec<murmur_common::trace::PlantRow>,
    ctl_rows: Vec<murmur_common::trace::ControllerRow>,
    joined: Vec<TraceRow>,
    sensor_log: Vec<Outcome>,
    actuator_log: Vec<Outcome>,
}

impl Streams {
    /// Takes what both endpoints have made final and writes it.
    fn round(
        &mut self,
        plant: &mut PlantEndpoint,
        ctl: &mut ControllerEndpoint,
        folder: &mut FolderWriter,
        on_round: &mut impl FnMut(RoundOut<'_>),
    ) -> Result<(), OutputError> {
        plant.take_rows(&mut self.plant_rows);
        ctl.take_rows(&mut self.ctl_rows);
        self.joiner.plant(self.plant_rows.drain(..));
        self.joiner.controller(self.ctl_rows.drain(..));
        let first = folder.samples();
        self.joined.clear();
        while let Some(row) = self.joiner.pop() {
            folder.row(&row)?;
            self.joined.push(row);
        }
        plant.take_link_log(&mut self.sensor_log);
        plant.take_actuator_log(&mut self.actuator_log);
        on_round(RoundOut {
            first,
            rows: &self.joined,
            sensor: &self.sensor_log,
            actuator: &self.actuator_log,
        });
        let mut released = Vec::new();
        self.sensor
            .push(&mut self.sensor_log, plant.undecided_floor(), &mut released)?;
        self.actuator.push(
            &mut self.actuator_log,
            plant.actuator_undecided_floor(),
            &mut released,
        )?;
        folder.links(released);
        Ok(())
    }
}

/// The lockstep exchange of the two endpoints until both have stopped, calling
/// `on_round` after each round; the signal that stopped it, if one did.
fn drive<E>(
    plant: &mut PlantEndpoint,
    ctl: &mut ControllerEndpoint,
    mut on_round: impl FnMut(&mut PlantEndpoint, &mut ControllerEndpoint) -> Result<(), E>,
) -> Result<Option<Interrupt>, E> {
    let mut sensor_out = Vec::new();
    let mut offers = Vec::new();
    // The same exchange as the nodes' lockstep: the controller's Done (its bound, with the
    // messages it offered) then the plant's Grant, and so on.
    let cp = ctl.advance(SimTime::ZERO, &mut offers);
    hand_over(plant, &mut offers, cp.offers_before);
    loop {
        // One relaxed-cost check per round: an uninterrupted run is unchanged.
        if let Some(i) = crate::signals::interrupted() {
            plant.abort(&i.to_string());
            ctl.abort(&i.to_string());
            return Ok(Some(i));
        }
        let pp = plant.advance(&mut sensor_out);
        for d in sensor_out.drain(..) {
            ctl.deliver(d);
        }
        if pp.finished && plant.stop() != Some(&PlantStop::Horizon) {
            ctl.finish_after_plant(plant.rows_recorded(), &mut offers);
            hand_over(plant, &mut offers, ctl.simulated());
            return Ok(None);
        }
        let cp = ctl.advance(pp.sensor_known_before, &mut offers);
        if let Some(ControllerStop::Failed(_)) = ctl.stop() {
            hand_over(plant, &mut offers, ctl.simulated());
            plant.abort("the controller failed");
            return Ok(None);
        }
        hand_over(plant, &mut offers, cp.offers_before);
        on_round(plant, ctl)?;
        if pp.finished && cp.finished {
            return Ok(None);
        }
    }
}

/// The controller's offers and its bound, handed to the plant's side (where the medium
/// decides their fates), as its `Done` and actuator frames do over Zenoh.
fn hand_over(plant: &mut PlantEndpoint, offers: &mut Vec<Offer<Downlink>>, bound: SimTime) {
    for o in offers.drain(..) {
        // murmur's own controller offers in order, at sample instants, with growing
        // sequence numbers: the checks are for controllers written elsewhere.
        if let Err(e) = plant.offer(o) {
            plant.abort(&format!("the controller broke the protocol: {e}"));
        }
    }
    plant.controller_done(bound);
}

/// Build the run from both endpoints (which hold every row: nothing took any).
pub fn finish(scenario: &Scenario, plant: &mut PlantEndpoint, ctl: &mut ControllerEndpoint) -> Run {
    let p = plant.report(None);
    let c = ctl.report(None);
    let events = |link: &str, log: &[Outcome]| -> Vec<LinkEvent> {
        log.iter()
            .map(|o| LinkEvent::from_outcome(link, o))
            .collect()
    };
    let mut run = crate::assemble::assemble(scenario, plant.rows(), ctl.rows(), &p, &c);
    run.links = merge_link_events(
        &events("sensor", plant.link_log()),
        &events("actuator", plant.actuator_log()),
    );
    run
}
