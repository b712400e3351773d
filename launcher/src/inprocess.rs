//! The in-process runner: the plant and the controller endpoints composed in one process,
//! exchanging the same messages and progress bounds as the networked co-simulation, so
//! the two give identical traces and channel statistics.

use crate::assemble::{assemble, Run};
use murmur_common::config::Scenario;
use murmur_common::time::SimTime;
use murmur_common::trace::{merge_link_events, LinkEvent, RunStatus};
use murmur_controller::endpoint::{ControllerEndpoint, ControllerStop, EndpointError as CtlError};
use murmur_plant::endpoint::{EndpointError as PlantError, PlantEndpoint, PlantStop};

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
}

/// Run a validated scenario to its horizon, or until the funnel is left or a state
/// diverges, or a signal arrives ([`crate::signals`]): then it stops at the current
/// round and the run's status is `interrupted`.
pub fn run(scenario: &Scenario) -> Result<Run, RunError> {
    run_with(scenario, |_, _| {})
}

/// [`run`], calling `on_round` with both endpoints after each round of the exchange (the
/// live view reads their rows and link logs there). The hook only reads: the run is the
/// same with any hook.
pub fn run_with(
    scenario: &Scenario,
    mut on_round: impl FnMut(&PlantEndpoint, &ControllerEndpoint),
) -> Result<Run, RunError> {
    let mut plant = PlantEndpoint::new(scenario)?;
    let mut ctl = ControllerEndpoint::new(scenario)?;
    let mut sensor_out = Vec::new();
    let mut actuator_out = Vec::new();
    // The same exchange as the nodes' lockstep: the controller's Done (bound and, on an
    // ALOHA pair, its transmissions) then the plant's Grant, and so on.
    let mut actuator_bound = ctl
        .advance(SimTime::ZERO, &mut actuator_out)
        .actuator_known_before;
    let mut ctl_tx = ctl.tx_report();
    let mut interrupted = None;
    loop {
        // One relaxed-cost check per round: an uninterrupted run is unchanged.
        if let Some(i) = crate::signals::interrupted() {
            plant.abort(&i.to_string());
            ctl.abort(&i.to_string());
            interrupted = Some(i);
            break;
        }
        plant.peer_tx(&ctl_tx);
        let pp = plant.advance(actuator_bound, &mut sensor_out);
        for d in sensor_out.drain(..) {
            ctl.deliver(d);
        }
        if pp.finished && plant.stop() != Some(&PlantStop::Horizon) {
            ctl.finish_after_plant(plant.rows().len() as u64, &mut actuator_out);
            break;
        }
        ctl.peer_tx(&plant.tx_report());
        let cp = ctl.advance(pp.sensor_known_before, &mut actuator_out);
        ctl_tx = ctl.tx_report();
        for d in actuator_out.drain(..) {
            plant.deliver(d);
        }
        if let Some(ControllerStop::Failed(_)) = ctl.stop() {
            plant.abort("the controller failed");
            break;
        }
        actuator_bound = cp.actuator_known_before;
        on_round(&plant, &ctl);
        if pp.finished && cp.finished {
            break;
        }
    }
    let mut run = finish(scenario, &mut plant, &mut ctl);
    if let Some(i) = interrupted {
        run.summary.status = RunStatus::Interrupted;
        run.summary.status_detail = Some(format!("murmur: {i}"));
    }
    Ok(run)
}

/// Build the run from both endpoints.
pub fn finish(scenario: &Scenario, plant: &mut PlantEndpoint, ctl: &mut ControllerEndpoint) -> Run {
    let p = plant.report(None);
    let c = ctl.report(None);
    let events = |link: &str, log: &[murmur_common::channel::Outcome]| -> Vec<LinkEvent> {
        log.iter()
            .map(|o| LinkEvent::from_outcome(link, o))
            .collect()
    };
    let mut run = assemble(scenario, plant.rows(), ctl.rows(), &p, &c);
    run.links = merge_link_events(
        &events("sensor", plant.link_log()),
        &events("actuator", ctl.link_log()),
    );
    run
}
