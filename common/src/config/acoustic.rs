//! What the predictor (`controller.compensation.kind = "predictor"`) and the vehicle's
//! playback buffer derive from the scenario, identically on both sides.

use super::{LinkId, Medium, Scenario};
use crate::channel::TdmaSchedule;
use crate::state::Actuation;
use crate::time::SimTime;

impl Scenario {
    /// The TDMA schedule, if the medium is a half-duplex pair under TDMA.
    pub fn tdma(&self) -> Option<TdmaSchedule> {
        match self.medium() {
            Ok(Medium::Tdma(t)) => Some(t),
            _ => None,
        }
    }

    /// The command the vehicle applies before the first packet plays:
    /// `controller.compensation.default_thrust_n`, else the trim thrust −X_u|u| V² at the
    /// reference's speed V with the controller's model; no moments.
    pub fn default_command(&self) -> Actuation {
        let thrust = self
            .controller
            .compensation
            .default_thrust_n
            .unwrap_or_else(|| {
                let v = self.reference.at(0.0).eta_d_dot.norm();
                let x_uu = self
                    .controller
                    .model
                    .params(&self.vehicle)
                    .map(|p| p.x_uu)
                    .unwrap_or(0.0);
                -x_uu * v * v
            });
        Actuation {
            tau_x_n: thrust,
            ..Actuation::default()
        }
    }

    /// When a packet sent at `t_send` starts to apply: its arrival at the latest (airtime
    /// of its modelled payload + propagation + jitter bound), rounded up to the next sample,
    /// then to the next instant of the command grid
    /// ([`CommandGrid::first_command_at`](crate::controller_model::CommandGrid::first_command_at)).
    pub fn packet_first_command(&self, t_send: SimTime) -> SimTime {
        let arrive = self.packet_arrival(t_send);
        match self.command_spacing() {
            Some(d) => self
                .controller
                .compensation
                .command_grid
                .first_command_at(arrive, d),
            None => arrive,
        }
    }

    /// When a packet sent at `t_send` has arrived at the latest (airtime of its modelled
    /// payload + propagation + jitter bound), rounded up to the next sample.
    pub fn packet_arrival(&self, t_send: SimTime) -> SimTime {
        self.on_sample_grid(t_send + self.worst_latency(LinkId::Actuator))
    }

    /// Δ, the spacing of a packet's commands, on a TDMA pair (the automatic spacing follows
    /// the cycle).
    pub fn command_spacing(&self) -> Option<SimTime> {
        let cycle = self.tdma()?.cycle();
        Some(
            self.controller
                .compensation
                .spacing(self.time.sample(), cycle.as_secs_f64()),
        )
    }

    /// The longest wait from a packet's transmission to its first command, s: the latest
    /// arrival on the sample grid, plus up to Δ − T_s on the mission's command grid.
    fn worst_first_command_s(&self) -> f64 {
        let arrive = self.packet_arrival(SimTime::ZERO);
        let wait = match (
            self.controller.compensation.command_grid,
            self.command_spacing(),
        ) {
            (crate::controller_model::CommandGrid::Mission, Some(d)) => {
                d.saturating_sub(self.time.sample())
            }
            _ => SimTime::ZERO,
        };
        (arrive + wait).as_secs_f64()
    }

    /// The latest arrival after a transmission starts on `id`: the airtime of its modelled
    /// payload + propagation + jitter bound (zero for a link that cannot be built).
    fn worst_latency(&self, id: LinkId) -> SimTime {
        self.link_model(id)
            .map(|l| l.airtime(self.payload_bytes(id)) + l.reception_tail())
            .unwrap_or(SimTime::ZERO)
    }

    /// `t` rounded up to the next sample.
    fn on_sample_grid(&self, t: SimTime) -> SimTime {
        let ts = self.time.sample().as_nanos().max(1);
        SimTime::from_nanos(t.as_nanos().div_ceil(ts) * ts)
    }
}

impl Scenario {
    /// The largest surge force the actuators can give, N (`None`: unlimited).
    fn max_thrust_n(&self) -> Option<f64> {
        use crate::actuators::ThrustConfig;
        let a = &self.vehicle.actuators;
        if !a.enabled {
            return None;
        }
        match a.thrust {
            ThrustConfig::Unlimited => None,
            ThrustConfig::Limit { max_n } => Some(max_n),
            ThrustConfig::Propeller {
                coefficient,
                max_rpm,
                ..
            } => {
                let n = max_rpm * std::f64::consts::TAU / 60.0;
                Some(coefficient * n * n)
            }
        }
    }

    /// When the first command can apply, s: the sample at t = 0 reaches the controller
    /// (airtime + propagation + jitter bound), which sends at once (or at its next
    /// actuator slot on a TDMA pair), and the command takes the actuator link's latency.
    pub fn first_command_s(&self) -> f64 {
        let arrive = self.on_sample_grid(self.worst_latency(LinkId::Sensor));
        let send = match self.tdma() {
            Some(t) => {
                let (s, c) = (t.actuator_start().as_nanos(), t.cycle().as_nanos().max(1));
                let k = arrive.as_nanos().saturating_sub(s).div_ceil(c);
                self.on_sample_grid(SimTime::from_nanos(s + k * c))
            }
            None => arrive,
        };
        (send + self.worst_latency(LinkId::Actuator)).as_secs_f64()
    }

    /// The RK4 step of the controller's model, in its predictor and in the vehicle's plan
    /// tracker ([`CompensationConfig::model_step`](crate::controller_model::CompensationConfig::model_step)).
    pub fn model_step(&self) -> crate::time::SimTime {
        let comp = &self.controller.compensation;
        comp.model_step(self.time.sample(), self.time.plant_step())
    }

    /// The delay-feasibility rules R1–R3 of [`crate::feasibility`] for this scenario: the
    /// start from `[initial]`, the first command's latency from the links
    /// ([`first_command_s`](Self::first_command_s)), the vehicle's top speed from its
    /// thrust limit and surge drag (unlimited without `[vehicle.actuators]`), and, with
    /// `kind = "predictor"`, R3 over two cycles and the packet's latency for a matched model,
    /// or under `[controller.compensation.uncertainty]` when it is stated.
    pub fn feasibility(&self) -> crate::feasibility::Feasibility {
        use crate::feasibility::{check_funnel, FeasibilityInput};
        use nalgebra::Vector3;
        let r = self.reference.at(0.0);
        let x0 = self.initial_state();
        let s0 = x0.eta - r.eta_d;
        let v0 = crate::math::r1(&x0.zeta) * x0.varpi.fixed_rows::<3>(0);
        let p = self.vehicle.params().ok();
        let x_uu = p.as_ref().map_or(0.0, |p| p.x_uu);
        let mass: f64 = p.as_ref().map_or(1.0, |p| p.mass_kg() - p.x_udot).max(1e-9);
        let u0 = x0.varpi[0];
        let drag = (-x_uu * u0 * u0 / mass).abs();
        let speed_d = r.eta_d_dot.norm();
        let v_max = match (self.max_thrust_n(), x_uu < 0.0) {
            (Some(f), true) => (f / -x_uu).sqrt(),
            _ => f64::INFINITY,
        };
        let t1 = self.first_command_s();
        let u = self.controller.compensation.uncertainty;
        let tp = match self.tdma() {
            Some(t) if self.is_predictive() => {
                self.worst_first_command_s() + t.cycle().as_secs_f64() * 2.0
            }
            _ => 0.0,
        };
        let input = FeasibilityInput {
            s0,
            s0_dot: v0 - r.eta_d_dot,
            coast_accel: Vector3::repeat(r.eta_d_ddot.norm() + drag),
            spare_speed_m_s: if v_max.is_finite() {
                v_max - speed_d
            } else {
                1e9
            },
            first_command_s: t1,
            unmodelled_velocity_m_s: u.map_or(0.0, |u| u.velocity_m_s),
            unmodelled_accel_m_s2: u.map_or(0.0, |u| u.acceleration_m_s2),
            prediction_horizon_s: tp,
            margin: 0.5,
        };
        check_funnel(&self.funnel(), &input)
    }
}
