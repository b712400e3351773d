//! The in-process runner: the plant and the controller composed in one process, stepped
//! on the same integer clock as the networked co-simulation.
//!
//! Per sample k, at t = k T_s:
//! 1. the plant's state x(t) is measured (the sensor link);
//! 2. the funnel is checked on the true error s(t); a violation stops the run;
//! 3. the controller computes τ̌(t) and the trigger decides whether to send it;
//! 4. a sent τ̌ crosses the actuator link and is applied from the first sample at or after
//!    its arrival (with the ideal link: at once); until the first command the plant
//!    applies τ = 0;
//! 5. the plant integrates [t, t + T_s) with τ held (RK4 at the plant step).

use murmur_common::config::Scenario;
use murmur_common::state::Actuation;
use murmur_common::time::SimTime;
use murmur_common::trace::{RunStatus, Summary, SummaryBuilder, TraceRow};
use murmur_controller::{ControlError, EventTriggeredController};
use murmur_plant::{Dynamics, PlantError, PlantSim};

/// A finished (or stopped) run: the per-sample trace and its summary.
#[derive(Debug, Clone)]
pub struct Run {
    /// One row per simulated sample.
    pub trace: Vec<TraceRow>,
    /// The summary, with the status saying how the run ended.
    pub summary: Summary,
}

/// Why a run could not start. Failures during a run are not errors: they end the run
/// with a status in its summary, and the trace up to that point is kept.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The vehicle parameters are invalid.
    #[error("vehicle parameters: {0}")]
    Params(String),
    /// The plant could not be built.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The controller could not be built.
    #[error("controller: {0}")]
    Controller(#[from] ControlError),
}

/// Run a validated scenario to its horizon, or until the funnel is left or a state
/// diverges.
pub fn run(scenario: &Scenario) -> Result<Run, RunError> {
    let params = scenario
        .vehicle
        .params()
        .map_err(|e| RunError::Params(e.to_string()))?;
    let dynamics = Dynamics::new(&params)?;
    let mut plant = PlantSim::new(
        dynamics,
        scenario.initial.state(),
        scenario.time.plant_step(),
    )?;
    let mut controller = EventTriggeredController::from_scenario(scenario)?;
    let funnel = scenario.funnel();
    let sample = scenario.time.sample();
    let samples = scenario.time.samples();
    let mut summary = SummaryBuilder::new(
        &scenario.name,
        &controller.trigger().name(),
        SimTime::from_secs_f64(scenario.time.steady_state_from_s).unwrap_or(SimTime::ZERO),
        sample,
    );
    let mut trace = Vec::with_capacity(samples as usize);
    let mut tau_applied = Actuation::default();
    let mut status = (RunStatus::Complete, None);
    for k in 0..samples {
        let t = SimTime::from_nanos(k * sample.as_nanos());
        let t_s = t.as_secs_f64();
        let x = *plant.state();
        let r = scenario.reference.at(t_s);
        let s = x.eta - r.eta_d;
        if let Some((axis, side)) = funnel.violation(t_s, &s) {
            summary.violate(t, axis, side);
            status = (
                RunStatus::FunnelViolation,
                Some(format!("s{} left the funnel at t = {t_s:.3} s", axis + 1)),
            );
            break;
        }
        let step = match controller.step(t, &x) {
            Ok(step) => step,
            Err(e) => {
                status = (RunStatus::Diverged, Some(e.to_string()));
                break;
            }
        };
        if let Some(tau) = &step.send {
            tau_applied = Actuation::from_vector(tau);
        }
        let mut row = TraceRow {
            t_s,
            x: x.eta[0],
            y: x.eta[1],
            z: x.eta[2],
            phi: x.zeta[0],
            theta: x.zeta[1],
            psi: x.zeta[2],
            u: x.varpi[0],
            v: x.varpi[1],
            w: x.varpi[2],
            p: x.varpi[3],
            q: x.varpi[4],
            r: x.varpi[5],
            x_d: r.eta_d[0],
            y_d: r.eta_d[1],
            z_d: r.eta_d[2],
            s1: s[0],
            s2: s[1],
            s3: s[2],
            lower1: 0.0,
            lower2: 0.0,
            lower3: 0.0,
            upper1: 0.0,
            upper2: 0.0,
            upper3: 0.0,
            tau_check_x: step.law.tau_check[0],
            tau_check_m: step.law.tau_check[1],
            tau_check_n: step.law.tau_check[2],
            tau_x: tau_applied.tau_x_n,
            tau_m: tau_applied.tau_m_nm,
            tau_n: tau_applied.tau_n_nm,
            event: u8::from(step.send.is_some()),
            nn1: step.law.nn_outputs[0],
            nn2: step.law.nn_outputs[1],
            nn3: step.law.nn_outputs[2],
            nn4: step.law.nn_outputs[3],
            nn5: step.law.nn_outputs[4],
            nn6: step.law.nn_outputs[5],
            epsilon_hat: step.law.epsilon_hat,
        };
        row.set_bounds(&funnel, t_s);
        summary.record(t, &row);
        trace.push(row);
        if let Err(e) = plant.advance_to(t + sample, &tau_applied) {
            status = (RunStatus::Diverged, Some(format!("plant: {e}")));
            break;
        }
    }
    Ok(Run {
        trace,
        summary: summary.finish(status.0, status.1),
    })
}
