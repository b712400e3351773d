//! Design study for issue 8: can the paper's law hold its prescribed funnel over a 1 km WHOI
//! PSK-5000 modem pair (TDMA), on a REMUS 100 with its real actuator limits, in a current
//! and with model mismatch?
//!
//! One process closes the loop: the plant ([`VehicleSim`]: Prestero's model with the
//! actuators of `murmur_plant::actuators` and the current of `murmur_plant::current`), a
//! TDMA timing model ([`LoopTiming`]: one sensor slot, then one actuator slot), seeded
//! Bernoulli loss on each link, the vehicle's [`Playback`] buffer, and either
//!
//! - `--mode predictive`: [`PredictiveController`] (predictor + residual observer + PPC
//!   packets of H commands from the paper's [`ControlLaw`]), or
//! - `--mode off`: the paper's law fed the last state received, stepped every 5 ms, its
//!   latest τ̌ sent in each actuator slot and applied on arrival.
//!
//! ```sh
//! cargo run --release -p murmur-controller --example acoustic_design -- --help
//! cargo run --release -p murmur-controller --example acoustic_design -- --study
//! ```
//!
//! Per 5 ms sample t, in this order: the funnel is checked on the true error; at a cycle's
//! start the vehicle samples and sends a sensor report; reports that have arrived reach the
//! controller; at the actuator slot's start the controller sends a packet (first command
//! at the packet's known arrival time, on the 5 ms grid); the vehicle plays the command
//! due and integrates the sample. Everything runs on the integer clock; every random draw
//! comes from a ChaCha8 generator seeded from `--seed`.

use clap::Parser;
use murmur_common::actuators::ActuatorConfig;
use murmur_common::config::{PerformanceConfig, Scenario, VehicleConfig};
use murmur_common::controller_model::{
    CommandGrid, CompensationConfig, CompensationMode, ControllerModelConfig, ObserverConfig,
};
use murmur_common::environment::{CurrentConfig, GaussMarkovConfig};
use murmur_common::feasibility::{check_funnel, FeasibilityInput, LoopTiming};
use murmur_common::funnel::Funnel;
use murmur_common::packet::{CommandPacket, SensorReport};
use murmur_common::params::ParamSet;
use murmur_common::reference::Reference;
use murmur_common::state::{Actuation, VehicleState};
use murmur_common::time::SimTime;
use murmur_controller::compensated::PredictiveController;
use murmur_controller::ppc::PacketPlanner;
use murmur_controller::predictor::Predictor;
use murmur_controller::ControlLaw;
use murmur_plant::actuators::ActuatorModel;
use murmur_plant::current::CurrentModel;
use murmur_plant::playback::Playback;
use murmur_plant::vehicle::VehicleSim;
use murmur_plant::Dynamics;
use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Mode {
    /// Predictor + observer + packetised predictive control.
    Predictive,
    /// The paper's law fed the last state received, commands applied on arrival.
    Off,
}

/// The design study's knobs. Defaults are the chosen mission (see the README's study).
#[derive(Debug, Clone, Parser)]
#[command(
    about = "Issue 8 design study: the paper's law over a TDMA acoustic loop on a REMUS 100 with real limits"
)]
struct Args {
    /// Compensation mode.
    #[arg(long, value_enum, default_value = "predictive")]
    mode: Mode,
    /// Range between the modems, m (one-way delay = range / 1500 m/s + airtime).
    #[arg(long, default_value_t = 1000.0)]
    range_m: f64,
    /// Modem bit rate, bit/s.
    #[arg(long, default_value_t = 5000.0)]
    bitrate_bps: f64,
    /// H, commands per packet (19 fill one 256-byte frame).
    #[arg(long, default_value_t = 19)]
    commands: usize,
    /// Δ, spacing of the commands, s (0: automatic, HΔ ≥ `coverage` TDMA cycles).
    #[arg(long, default_value_t = 0.0)]
    spacing_s: f64,
    /// With automatic spacing, how many TDMA cycles one packet covers (> 1 rides through
    /// lost packets).
    #[arg(long, default_value_t = 2.5)]
    coverage: f64,
    /// Horizon, s.
    #[arg(long, default_value_t = 120.0)]
    horizon_s: f64,
    /// The plant's parameter set.
    #[arg(long, default_value = "prestero")]
    plant_set: String,
    /// λ ∈ [0, 1]: the plant's parameters are prestero + λ (prestero-alternative − prestero)
    /// (B, Y_v|v|, K_p|p|, K_ṗ); 1 is the full alternative set. Ignored if 0.
    #[arg(long, default_value_t = 0.0)]
    mismatch: f64,
    /// Plant parameter overrides, NAME=VALUE (field names of VehicleParams).
    #[arg(long)]
    plant_override: Vec<String>,
    /// The controller's model parameter set.
    #[arg(long, default_value = "prestero")]
    model_set: String,
    /// Constant current speed, m/s.
    #[arg(long, default_value_t = 0.0)]
    current_m_s: f64,
    /// Direction the current flows to, deg from north (default: across the helix's start).
    #[arg(long, default_value_t = 0.0)]
    current_dir_deg: f64,
    /// Gauss–Markov variation σ per horizontal axis, m/s (0: none).
    #[arg(long, default_value_t = 0.0)]
    current_sigma_m_s: f64,
    /// Gauss–Markov correlation time, s.
    #[arg(long, default_value_t = 60.0)]
    current_tau_s: f64,
    /// Disable the residual observer.
    #[arg(long)]
    no_observer: bool,
    /// Bernoulli loss probability of each message, both links.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Seed of the loss and current draws and of the initial-offset draw.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Draw the initial offset from the seed (uniform in ±[1.0, 0.5, 0.3] m) instead of
    /// using `--s0`.
    #[arg(long)]
    random_start: bool,
    /// Initial position offset from η_d(0), m.
    #[arg(long, num_args = 3, default_values_t = [1.0, 0.5, 0.3], allow_hyphen_values = true)]
    s0: Vec<f64>,
    /// Cruise speed of the helix, m/s.
    #[arg(long, default_value_t = 1.2)]
    speed_m_s: f64,
    /// Helix radius, m.
    #[arg(long, default_value_t = 30.0)]
    radius_m: f64,
    /// Helix descent rate, m/s (negative: ascending).
    #[arg(long, default_value_t = -0.1, allow_hyphen_values = true)]
    descent_m_s: f64,
    /// Depth of the helix at t = 0, m.
    #[arg(long, default_value_t = 20.0)]
    depth_m: f64,
    /// ϱ, m.
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    varrho: f64,
    /// γ1 (all three).
    #[arg(long, default_value_t = 0.1)]
    gamma_1: f64,
    /// γ2 (all six).
    #[arg(long, default_value_t = 5.0)]
    gamma_2: f64,
    /// κ1.
    #[arg(long, default_value_t = 1.0)]
    kappa_1: f64,
    /// κ2.
    #[arg(long, default_value_t = 0.1)]
    kappa_2: f64,
    /// ς and ι (RBF and ε̂ learning rates).
    #[arg(long, default_value_t = 0.1)]
    learning: f64,
    /// μ0 of the s1 axis, m (s2, s3 get half).
    #[arg(long, default_value_t = 10.0)]
    mu0: f64,
    /// g, funnel decay rate (all axes), 1/s.
    #[arg(long, default_value_t = 0.05)]
    g: f64,
    /// Anti-windup: bound α_u to [u_min, u_max] m/s and |α_q|, |α_r| to rate_max rad/s
    /// (three numbers; none: the paper's law).
    #[arg(long, num_args = 3, allow_hyphen_values = true)]
    alpha_limits: Option<Vec<f64>>,
    /// Anti-windup: hold Ŵ and ε̂ after a (predicted) saturated sample.
    #[arg(long)]
    freeze: bool,
    /// The vehicle's default command before the first packet plays: τX, N (negative: the
    /// trim thrust −X_u|u| V² of the cruise speed).
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    default_thrust_n: f64,
    /// Ideal actuators (the paper's unlimited τ).
    #[arg(long)]
    ideal_actuators: bool,
    /// Restart the law's DSC filters and β at every new measurement.
    #[arg(long)]
    reset_filters: bool,
    /// ξ, the DSC filter time constant, s.
    #[arg(long, default_value_t = 0.05)]
    xi_s: f64,
    /// Upload a first packet with the mission plan: planned at t = 0 from the known initial
    /// state and playing from t = 0 (instead of the default command until the first TDMA
    /// packet arrives).
    #[arg(long)]
    preload: bool,
    /// Print each observer update and packet.
    #[arg(long)]
    verbose: bool,
    /// Write a CSV trace of the run.
    #[arg(long)]
    trace: Option<String>,
    /// Run the study's table (matched/off/mismatch/current/seeds).
    #[arg(long)]
    study: bool,
    /// Bisect the largest range that holds (for the other settings), over `--seeds`.
    #[arg(long)]
    frontier: bool,
    /// Seeds per point in `--study` and `--frontier`.
    #[arg(long, default_value_t = 5)]
    seeds: u64,
}

/// One run's outcome.
#[derive(Debug, Clone, Default)]
struct Outcome {
    held: bool,
    violation: Option<(f64, usize)>,
    plan_failure: Option<String>,
    mse: [f64; 3],
    peak_tau: [f64; 3],
    sat_frac: [f64; 3],
    packets_sent: u64,
    packets_lost: u64,
    reports_lost: u64,
    late_commands: u64,
    beyond_samples: u64,
    resyncs: u64,
    mean_residual_m: f64,
    estimate: Option<String>,
    max_abs_s: [f64; 3],
    peak_roll: f64,
}

fn parse_set(s: &str) -> ParamSet {
    match s {
        "prestero-alternative" | "alternative" => ParamSet::PresteroAlternative,
        _ => ParamSet::Prestero,
    }
}

/// The mission and controller of the study, as a scenario (the parts `Scenario` holds).
fn scenario(a: &Args) -> Scenario {
    let text = include_str!("../../scenarios/paper.toml");
    let mut s = match Scenario::from_toml_str(text) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("paper.toml: {e}");
            std::process::exit(1);
        }
    };
    s.time.horizon_s = a.horizon_s;
    let mut overrides: std::collections::BTreeMap<String, f64> = Default::default();
    if a.mismatch != 0.0 {
        let (p, q) = (
            murmur_common::params::VehicleParams::prestero(),
            murmur_common::params::VehicleParams::alternative(),
        );
        let mix = |x: f64, y: f64| x + a.mismatch * (y - x);
        overrides.insert("buoyancy_n".into(), mix(p.buoyancy_n, q.buoyancy_n));
        overrides.insert("y_vv".into(), mix(p.y_vv, q.y_vv));
        overrides.insert("k_pp".into(), mix(p.k_pp, q.k_pp));
        overrides.insert("k_pdot".into(), mix(p.k_pdot, q.k_pdot));
    }
    overrides.extend(a.plant_override.iter().filter_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        Some((k.to_string(), v.parse().ok()?))
    }));
    s.vehicle = VehicleConfig::with_set(parse_set(&a.plant_set), overrides);
    s.reference = Reference::Helix {
        radius_m: a.radius_m,
        rate_rad_s: a.speed_m_s / a.radius_m,
        descent_m_s: a.descent_m_s,
        centre_m: [0.0, 0.0, a.depth_m],
    };
    let c = &mut s.controller;
    c.varrho_m = a.varrho;
    c.gamma_1 = [a.gamma_1; 3];
    c.gamma_2 = [a.gamma_2; 6];
    c.kappa_1 = a.kappa_1;
    c.xi_s = a.xi_s;
    c.kappa_2 = a.kappa_2;
    c.adaptation.varsigma = a.learning;
    c.adaptation.iota = a.learning;
    c.performance = PerformanceConfig {
        mu_0: [a.mu0, a.mu0 / 2.0, a.mu0 / 2.0],
        g: [a.g; 3],
        ..PerformanceConfig::paper()
    };
    s
}

fn ns(secs: f64) -> SimTime {
    SimTime::from_secs_f64(secs).unwrap_or(SimTime::ZERO)
}

fn run(a: &Args) -> Result<Outcome, String> {
    let s = scenario(a);
    let ts = s.time.sample();
    let step = s.time.plant_step();
    let plant_params = s.vehicle.params().map_err(|e| e.to_string())?;
    let model_cfg = ControllerModelConfig {
        set: Some(parse_set(&a.model_set)),
        ..ControllerModelConfig::default()
    };
    let model_params = model_cfg.params(&s.vehicle).map_err(|e| e.to_string())?;
    let act_cfg = if a.ideal_actuators {
        ActuatorConfig::default()
    } else {
        ActuatorConfig::remus100()
    };
    let plant_act = ActuatorModel::new(&act_cfg).map_err(|e| e.to_string())?;
    let model_act = ActuatorModel::new(model_cfg.actuators(&act_cfg)).map_err(|e| e.to_string())?;
    let current = CurrentConfig {
        gauss_markov: (a.current_sigma_m_s > 0.0).then_some(GaussMarkovConfig {
            time_constant_s: a.current_tau_s,
            sigma_m_s: [a.current_sigma_m_s, a.current_sigma_m_s, 0.0],
        }),
        ..CurrentConfig::constant(a.current_m_s, a.current_dir_deg.to_radians())
    };
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ 0x5eed);
    let s0 = if a.random_start {
        Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.3..0.3),
        )
    } else {
        Vector3::new(a.s0[0], a.s0[1], a.s0[2])
    };
    let r0 = s.reference.at(0.0);
    // Cruising along the tangent at the mission speed through the water (in a current the
    // vehicle already drifts with it: ν = [V, 0, 0] + R1ᵀ v_c).
    let zeta0 = Vector3::new(0.0, 0.0, r0.eta_d_dot[1].atan2(r0.eta_d_dot[0]));
    let vc_b =
        murmur_common::math::r1(&zeta0).transpose() * Vector3::from(current.velocity_ned_m_s);
    let x0 = VehicleState {
        eta: r0.eta_d + s0,
        zeta: zeta0,
        varpi: Vector6::new(a.speed_m_s + vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0),
    };
    let mut vehicle = VehicleSim::new(
        Dynamics::new(&plant_params).map_err(|e| e.to_string())?,
        x0,
        step,
        plant_act,
        CurrentModel::new(&current, CurrentConfig::seed(a.seed)),
    )
    .map_err(|e| e.to_string())?;
    let mut law = ControlLaw::new(&s.controller, &s.reference, &model_params, ts)
        .map_err(|e| e.to_string())?;
    if let Some(l) = &a.alpha_limits {
        law.set_virtual_limits(Some(murmur_controller::law::VirtualLimits {
            u_min_m_s: l[0],
            u_max_m_s: l[1],
            rate_max_rad_s: l[2],
        }));
    }
    let packet_bytes = CommandPacket::bytes_for(if a.mode == Mode::Off { 1 } else { a.commands });
    let timing = LoopTiming {
        bitrate_bps: a.bitrate_bps,
        ..LoopTiming::whoi_psk5000(a.range_m, SensorReport::PAYLOAD_BYTES, packet_bytes)
    };
    if let Some(p) = timing.problems().first() {
        return Err(p.clone());
    }
    let cycle = ns(timing.cycle_s());
    let sensor_slot = ns(timing.sensor_slot_s());
    let sensor_arrival = ns(timing.sensor_arrival_s());
    let packet_arrival = ns(timing.packet_arrival_s());
    let command_offset = ns(timing.command_offset_s());
    let observer = ObserverConfig {
        enabled: !a.no_observer,
        ..ObserverConfig::default()
    };
    let predictor = Predictor::new(&model_params, model_act, ts, step, observer.clone())
        .map_err(|e| e.to_string())?;
    let compensation = CompensationConfig {
        mode: CompensationMode::Predictive,
        commands: a.commands,
        spacing_s: a.spacing_s,
        coverage_cycles: a.coverage,
        // The study times each packet's first command from its own arrival.
        command_grid: CommandGrid::Arrival,
        command_sampling: Default::default(),
        clip_to_authority: true,
        observer,
        default_thrust_n: None,
        tracking: None,
        prediction_step: Default::default(),
        uncertainty: None,
    };
    if let Some(e) = compensation.validate(ts.as_secs_f64()).first() {
        return Err(e.to_string());
    }
    let spacing = compensation.spacing(ts, timing.cycle_s());
    let planner = PacketPlanner::new(
        compensation.commands,
        spacing,
        ts,
        compensation.clip_to_authority,
    )
    .map_err(|e| e.to_string())?
    .with_adaptation_freeze(a.freeze);
    let default = Actuation {
        tau_x_n: if a.default_thrust_n < 0.0 {
            -model_params.x_uu * a.speed_m_s * a.speed_m_s
        } else {
            a.default_thrust_n
        },
        ..Actuation::default()
    };
    let mut ctl = PredictiveController::new(law.clone(), predictor, planner, cycle, default)
        .with_filter_reset(a.reset_filters);
    let mut off_law = law;
    let mut off_state: Option<VehicleState> = None;
    let mut off_tau = Actuation::default();
    let mut off_seq = 0u64;
    let mut playback = Playback::new(default);
    let mut reports: Vec<(SimTime, SensorReport)> = Vec::new();
    let funnel = s.funnel();
    let n = s.time.samples();
    let mut out = Outcome {
        held: true,
        ..Outcome::default()
    };
    let mut sat = [0u64; 3];
    let (mut mse_n, mut residual_sum, mut residual_n) = (0u64, 0.0, 0u64);
    let mut report_seq = 0u64;
    if a.preload && a.mode == Mode::Predictive {
        let rep = SensorReport {
            seq: u64::MAX,
            t_sample: SimTime::ZERO,
            state: x0,
            applied_packet: None,
            received_mask: 0,
            newest_received: None,
            positions: [0.0; 3],
            force_estimate: [0.0; 6],
            current_estimate: [0.0; 3],
            default_command: default.as_vector().into(),
            corrections: None,
        };
        ctl.on_sensor(rep).map_err(|e| format!("observer: {e}"))?;
        if let Some(p) = ctl
            .packet(SimTime::ZERO, SimTime::ZERO)
            .map_err(|e| e.to_string())?
        {
            playback.deliver(SimTime::ZERO, p);
        }
    }
    let mut trace = match &a.trace {
        Some(path) => Some(std::fs::File::create(path).map_err(|e| e.to_string())?),
        None => None,
    };
    if let Some(f) = trace.as_mut() {
        let _ = writeln!(f, "t,s1,s2,s3,lo1,lo2,lo3,hi1,hi2,hi3,tau_x,tau_m,tau_n,sat_x,sat_m,sat_n,u,phi,theta,packet,psi,v,r");
    }
    for k in 0..n {
        let t = SimTime::from_nanos(k * ts.as_nanos());
        let t_s = t.as_secs_f64();
        let x = *vehicle.state();
        let r = s.reference.at(t_s);
        let err = x.eta - r.eta_d;
        if let Some((axis, _)) = funnel.violation(t_s, &err) {
            out.held = false;
            out.violation = Some((t_s, axis));
            break;
        }
        for i in 0..3 {
            out.max_abs_s[i] = out.max_abs_s[i].max(err[i].abs());
        }
        out.peak_roll = out.peak_roll.max(x.zeta[0].abs());
        if t_s >= s.time.steady_state_from_s {
            for i in 0..3 {
                out.mse[i] += err[i] * err[i];
            }
            mse_n += 1;
        }
        let phase = t.as_nanos() % cycle.as_nanos();
        let cycle_start = SimTime::from_nanos(t.as_nanos() - phase);
        // The vehicle's sensor slot.
        if phase == 0 {
            let p = vehicle.positions();
            let rep = SensorReport {
                seq: report_seq,
                t_sample: t,
                state: x,
                applied_packet: playback.playing(),
                received_mask: playback.received_mask(),
                newest_received: playback.newest_received(),
                positions: [p.delta_s_rad, p.delta_r_rad, p.n_rad_s],
                force_estimate: [0.0; 6],
                current_estimate: [0.0; 3],
                default_command: default.as_vector().into(),
                corrections: None,
            };
            report_seq += 1;
            if rng.random::<f64>() >= a.loss {
                reports.push((t + sensor_arrival, rep));
            } else {
                out.reports_lost += 1;
            }
        }
        // Reports that have arrived reach the controller.
        reports.sort_by_key(|(at, r)| (*at, r.seq));
        while reports.first().is_some_and(|(at, _)| *at <= t) {
            let (_, rep) = reports.remove(0);
            match a.mode {
                Mode::Predictive => {
                    ctl.on_sensor(rep).map_err(|e| format!("observer: {e}"))?;
                    if let Some(o) = ctl.last_observer() {
                        residual_sum += o.position_residual_m;
                        residual_n += 1;
                        if a.verbose {
                            let e = &o.estimate;
                            println!(
                                "t={t_s:7.3} report {} residual {:.3} m {:.3} m/s → v_c [{:.3} {:.3}] d [{:.2} {:.2} {:.2} {:.2} {:.2}]",
                                rep.seq, o.position_residual_m, o.velocity_residual_m_s,
                                e.current_ned[0], e.current_ned[1], e.force[0], e.force[1], e.force[2], e.force[4], e.force[5]
                            );
                        }
                    }
                }
                Mode::Off => off_state = Some(rep.state),
            }
        }
        if a.mode == Mode::Off {
            if let Some(xs) = off_state {
                match off_law.step(t, &xs) {
                    Ok(o) => off_tau = Actuation::from_vector(&o.tau_check),
                    Err(e) => {
                        // The stale state has left the funnel the law is defined in.
                        out.plan_failure.get_or_insert(format!("{e}"));
                    }
                }
            }
        }
        // The controller's actuator slot.
        if phase == sensor_slot.as_nanos() {
            let packet = match a.mode {
                Mode::Predictive => match ctl.packet(t, cycle_start + command_offset) {
                    Ok(p) => p,
                    Err(e) => {
                        out.plan_failure.get_or_insert(format!("t = {t_s:.3}: {e}"));
                        None
                    }
                },
                Mode::Off => off_state.map(|_| {
                    off_seq += 1;
                    CommandPacket {
                        seq: off_seq - 1,
                        t_sent: t,
                        t_first: t,
                        spacing: ts,
                        taus: vec![off_tau],
                        anchor: None,
                    }
                }),
            };
            if let Some(p) = packet {
                if a.verbose {
                    let taus: Vec<String> = p
                        .taus
                        .iter()
                        .take(6)
                        .map(|u| format!("[{:.2} {:.2} {:.2}]", u.tau_x_n, u.tau_m_nm, u.tau_n_nm))
                        .collect();
                    println!(
                        "t={t_s:7.3} packet {} from {:.3}: {} …",
                        p.seq,
                        p.t_first.as_secs_f64(),
                        taus.join(" ")
                    );
                }
                out.packets_sent += 1;
                if rng.random::<f64>() >= a.loss {
                    playback.deliver(cycle_start + packet_arrival, p);
                } else {
                    out.packets_lost += 1;
                }
            }
        }
        // The vehicle plays the command due and integrates the sample.
        let applied = playback.at(t);
        let rep = vehicle
            .advance_sample(t + ts, &applied.tau)
            .map_err(|e| e.to_string())?;
        let achieved = rep.achieved.as_vector();
        for (i, flag) in rep.saturated.as_array().into_iter().enumerate() {
            sat[i] += u64::from(flag);
            out.peak_tau[i] = out.peak_tau[i].max(achieved[i].abs());
        }
        if let Some(f) = trace.as_mut() {
            let (lo, hi) = (funnel.lower(t_s), funnel.upper(t_s));
            let _ = writeln!(
                f,
                "{t_s:.3},{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.4}",
                err[0], err[1], err[2], lo[0], lo[1], lo[2], hi[0], hi[1], hi[2],
                rep.achieved.tau_x_n, rep.achieved.tau_m_nm, rep.achieved.tau_n_nm,
                u8::from(rep.saturated.x), u8::from(rep.saturated.m), u8::from(rep.saturated.n),
                x.varpi[0], x.zeta[0], x.zeta[1],
                applied.packet.map_or(-1, |p| p as i64),
                x.zeta[2], x.varpi[1], x.varpi[5]
            );
        }
    }
    let samples = (vehicle.time().as_nanos() / ts.as_nanos()).max(1);
    for (i, n_sat) in sat.iter().enumerate() {
        out.sat_frac[i] = *n_sat as f64 / samples as f64;
        out.mse[i] /= mse_n.max(1) as f64;
    }
    let st = playback.stats();
    out.late_commands = st.late_commands;
    out.beyond_samples = st.samples_beyond_sequence;
    out.resyncs = ctl.law_resyncs();
    out.mean_residual_m = residual_sum / residual_n.max(1) as f64;
    if a.mode == Mode::Predictive {
        let e = ctl.predictor().estimate();
        out.estimate = Some(format!(
            "v_c [{:.3} {:.3}] d [{:.2} {:.2} {:.2} {:.2} {:.2}]",
            e.current_ned[0],
            e.current_ned[1],
            e.force[0],
            e.force[1],
            e.force[2],
            e.force[4],
            e.force[5]
        ));
    }
    Ok(out)
}

fn line(label: &str, a: &Args, o: &Outcome) -> String {
    let status = match o.violation {
        None => "held".to_string(),
        Some((t, axis)) => format!("left s{} at {t:.2} s", axis + 1),
    };
    format!(
        "{label:<44} {status:<20} mse [{:.4} {:.4} {:.4}] |s|max [{:.2} {:.2} {:.2}] peak τ [{:.2} {:.2} {:.2}] sat [{:.3} {:.3} {:.3}] pkts {}/{} lost, late {} beyond {} resid {:.3} m {}{}  (seed {})",
        o.mse[0], o.mse[1], o.mse[2], o.max_abs_s[0], o.max_abs_s[1], o.max_abs_s[2],
        o.peak_tau[0], o.peak_tau[1], o.peak_tau[2],
        o.sat_frac[0], o.sat_frac[1], o.sat_frac[2],
        o.packets_lost, o.packets_sent, o.late_commands, o.beyond_samples, o.mean_residual_m,
        o.estimate.as_deref().unwrap_or(""),
        o.plan_failure.as_ref().map(|f| format!(" [plan: {f}]")).unwrap_or_default(),
        a.seed
    )
}

fn run_print(label: &str, a: &Args) -> Option<Outcome> {
    match run(a) {
        Ok(o) => {
            println!("{}", line(label, a, &o));
            Some(o)
        }
        Err(e) => {
            println!("{label:<44} error: {e}");
            None
        }
    }
}

/// Fraction of `seeds` seeds (from `a.seed`) that hold.
fn holds(a: &Args, seeds: u64) -> (u64, u64) {
    let mut ok = 0;
    for k in 0..seeds {
        let b = Args {
            seed: a.seed + k,
            ..a.clone()
        };
        if run(&b).is_ok_and(|o| o.held) {
            ok += 1;
        }
    }
    (ok, seeds)
}

/// The largest range (to 25 m) at which every seed holds, searching [lo, hi].
fn frontier(a: &Args, lo: f64, hi: f64) -> f64 {
    let at = |r: f64| {
        let b = Args {
            range_m: r,
            ..a.clone()
        };
        let (ok, n) = holds(&b, a.seeds);
        ok == n
    };
    if !at(lo) {
        return 0.0;
    }
    let (mut lo, mut hi) = (lo, hi);
    if at(hi) {
        return hi;
    }
    while hi - lo > 25.0 {
        let mid = 0.5 * (lo + hi);
        if at(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

fn feasibility(a: &Args) {
    let s = scenario(a);
    let packet_bytes = CommandPacket::bytes_for(a.commands);
    let timing = LoopTiming {
        bitrate_bps: a.bitrate_bps,
        ..LoopTiming::whoi_psk5000(a.range_m, SensorReport::PAYLOAD_BYTES, packet_bytes)
    };
    let funnel = Funnel::new(&s.controller.performance);
    let v = a.speed_m_s;
    // Coasting: the reference turns at V²/R while the vehicle goes straight, and the trim
    // thrust keeps its speed (along-track deceleration ≈ 0).
    let input = FeasibilityInput {
        s0: Vector3::new(a.s0[0], a.s0[1], a.s0[2]).abs(),
        s0_dot: Vector3::zeros(),
        coast_accel: Vector3::repeat(v * v / a.radius_m),
        spare_speed_m_s: 1.57 - (v * v + a.descent_m_s * a.descent_m_s).sqrt(),
        first_command_s: if a.preload {
            0.0
        } else {
            timing.command_offset_s()
        },
        unmodelled_velocity_m_s: 0.0,
        unmodelled_accel_m_s2: 0.0,
        prediction_horizon_s: timing.prediction_horizon_s(0),
        margin: 0.5,
    };
    let show = |label: &str, f: &murmur_common::feasibility::Feasibility| {
        println!(
            "  {label}: {} (margins m: R1 [{:.2} {:.2} {:.2}] R2 [{:.2} {:.2} {:.2}] R3 [{:.2} {:.2} {:.2}])",
            if f.ok() { "ok".to_string() } else { f.warnings.join("; ") },
            f.start_margin_m[0], f.start_margin_m[1], f.start_margin_m[2],
            f.shrink_margin_m[0], f.shrink_margin_m[1], f.shrink_margin_m[2],
            f.steady_margin_m[0], f.steady_margin_m[1], f.steady_margin_m[2],
        )
    };
    println!(
        "timing at {:.0} m, {:.0} bps: cycle {:.2} s, sensor arrives {:.3} s, first command {:.3} s, T_p {:.2} s",
        a.range_m,
        a.bitrate_bps,
        timing.cycle_s(),
        timing.sensor_arrival_s(),
        timing.command_offset_s(),
        timing.prediction_horizon_s(0),
    );
    show("this funnel, matched model", &check_funnel(&funnel, &input));
    show(
        "this funnel, a 0.2 m/s current left unobserved",
        &check_funnel(
            &funnel,
            &FeasibilityInput {
                unmodelled_velocity_m_s: 0.2,
                ..input
            },
        ),
    );
    // The paper's Section 4: s(0) = [15, 5, 5] m from rest on a 4.92 m/s helix.
    let paper = Funnel::new(&PerformanceConfig::paper());
    show(
        "the paper's funnel and start, same link",
        &check_funnel(
            &paper,
            &FeasibilityInput {
                s0: Vector3::new(15.0, 5.0, 5.0),
                s0_dot: Vector3::new(0.0, 4.5, 2.0),
                coast_accel: Vector3::repeat(30.0 * 0.15 * 0.15),
                spare_speed_m_s: 1.57 - 4.92,
                ..input
            },
        ),
    );
}

/// One case of the study over `seeds` seeds with random starts: a summary line.
fn case(label: &str, b: &Args, seeds: u64, verbose: bool) {
    let mut held = 0;
    let mut exits: Vec<(f64, usize)> = Vec::new();
    let (mut mse, mut peak, mut sat) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    let mut n_ok = 0.0;
    for k in 0..seeds {
        let c = Args {
            seed: b.seed + k,
            random_start: true,
            ..b.clone()
        };
        match run(&c) {
            Ok(o) => {
                if verbose {
                    println!("    {}", line(label, &c, &o));
                }
                for i in 0..3 {
                    peak[i] = peak[i].max(o.peak_tau[i]);
                    sat[i] = sat[i].max(o.sat_frac[i]);
                }
                match o.violation {
                    None => {
                        held += 1;
                        n_ok += 1.0;
                        for (m, x) in mse.iter_mut().zip(o.mse) {
                            *m += x;
                        }
                    }
                    Some(v) => exits.push(v),
                }
            }
            Err(e) => println!("    {label}: error {e}"),
        }
    }
    let exit = exits
        .iter()
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(t, axis)| format!("first exit s{} at {t:.2} s", axis + 1))
        .unwrap_or_else(|| "-".into());
    let mse = if n_ok > 0.0 {
        format!(
            "[{:.3} {:.3} {:.4}]",
            mse[0] / n_ok,
            mse[1] / n_ok,
            mse[2] / n_ok
        )
    } else {
        "-".into()
    };
    println!(
        "{label:<52} held {held}/{seeds}  {exit:<24} MSE {mse:<24} peak τ [{:.2} {:.2} {:.2}]  sat max [{:.3} {:.3} {:.3}]",
        peak[0], peak[1], peak[2], sat[0], sat[1], sat[2]
    );
}

fn study(a: &Args) {
    feasibility(a);
    let n = a.seeds;
    let v = a.verbose;
    println!("\n# 1. matched model (plant and controller on prestero), still water, no loss");
    case("predictive, matched", a, n, v);
    case(
        "predictive, matched, 200 s",
        &Args {
            horizon_s: 200.0,
            ..a.clone()
        },
        n,
        v,
    );
    case(
        "predictive, matched, 10 % loss both links",
        &Args {
            loss: 0.1,
            ..a.clone()
        },
        n,
        v,
    );
    case(
        "predictive, matched, 20 % loss both links",
        &Args {
            loss: 0.2,
            ..a.clone()
        },
        n,
        v,
    );
    println!("\n# 2. compensation off: the paper's law fed the last state received");
    case(
        "off, matched",
        &Args {
            mode: Mode::Off,
            ..a.clone()
        },
        n,
        v,
    );
    case(
        "off, matched, ideal actuators",
        &Args {
            mode: Mode::Off,
            ideal_actuators: true,
            ..a.clone()
        },
        n,
        v,
    );
    println!("\n# 3. mismatch: plant prestero-alternative, model prestero, 0.2 m/s current across the start");
    let mis = Args {
        mismatch: 1.0,
        current_m_s: 0.2,
        ..a.clone()
    };
    case("predictive, alternative + 0.2 m/s", &mis, n, v);
    case(
        "predictive, alternative + 0.2 m/s, no observer",
        &Args {
            no_observer: true,
            ..mis.clone()
        },
        n,
        v,
    );
    case(
        "predictive, alternative, still water",
        &Args {
            current_m_s: 0.0,
            ..mis.clone()
        },
        n,
        v,
    );
    case(
        "predictive, alternative but B = 299 N, + 0.2 m/s",
        &Args {
            plant_override: vec!["buoyancy_n=299".into()],
            ..mis.clone()
        },
        n,
        v,
    );
    case(
        "predictive, only B = 306 N",
        &Args {
            mismatch: 0.0,
            current_m_s: 0.0,
            plant_override: vec!["buoyancy_n=306".into()],
            ..a.clone()
        },
        n,
        v,
    );
    for lam in [0.1, 0.2, 0.3, 0.4, 0.5] {
        case(
            &format!("predictive, mismatch λ = {lam} + 0.2 m/s"),
            &Args {
                mismatch: lam,
                ..mis.clone()
            },
            n,
            v,
        );
    }
    for cur in [0.1, 0.2, 0.3, 0.4] {
        case(
            &format!("predictive, matched + {cur} m/s"),
            &Args {
                current_m_s: cur,
                ..a.clone()
            },
            n,
            v,
        );
        case(
            &format!("predictive, matched + {cur} m/s, no observer"),
            &Args {
                current_m_s: cur,
                no_observer: true,
                ..a.clone()
            },
            n,
            v,
        );
    }
    case(
        "predictive, matched + 0.2 m/s ± GM σ 0.05 m/s, T 60 s",
        &Args {
            current_m_s: 0.2,
            current_sigma_m_s: 0.05,
            ..a.clone()
        },
        n,
        v,
    );
    println!("\n# 4. frontier: the largest range at which all {n} seeds hold (bisection to 25 m)");
    for (label, b, lo, hi) in [
        ("predictive, matched", a.clone(), 100.0, 6000.0),
        (
            "predictive, matched, 10 % loss",
            Args {
                loss: 0.1,
                ..a.clone()
            },
            100.0,
            6000.0,
        ),
        (
            "predictive, mismatch λ = 0.3 + 0.2 m/s",
            Args {
                mismatch: 0.3,
                ..mis.clone()
            },
            100.0,
            6000.0,
        ),
        (
            "off, matched",
            Args {
                mode: Mode::Off,
                ..a.clone()
            },
            1.0,
            2000.0,
        ),
    ] {
        let r = frontier(
            &Args {
                random_start: true,
                ..b.clone()
            },
            lo,
            hi,
        );
        let bytes = CommandPacket::bytes_for(if b.mode == Mode::Off { 1 } else { b.commands });
        let t = LoopTiming::whoi_psk5000(r, SensorReport::PAYLOAD_BYTES, bytes);
        println!(
            "{label:<52} {r:.0} m: actuator one-way {:.2} s, cycle {:.2} s, first command {:.2} s, T_p {:.2} s",
            t.actuator_delay_s(),
            t.cycle_s(),
            t.command_offset_s(),
            t.prediction_horizon_s(0)
        );
    }
}

fn main() {
    let a = Args::parse();
    if a.study {
        study(&a);
    } else if a.frontier {
        let r = frontier(&a, 100.0, 4000.0);
        println!("largest range holding in all {} seeds: {r:.0} m", a.seeds);
    } else {
        feasibility(&a);
        run_print(&format!("{:?}", a.mode), &a);
    }
}
