//! The two acoustic-link messages.

use super::{sealed, WireError, WireMessage};
use crate::state::{Actuation, VehicleState};
use crate::time::SimTime;
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// One sensor sample, plant → controller, on
/// [`Keys::sensor`](crate::keys::Keys::sensor): the full state measured at
/// `t_sample_ns`.
///
/// Fixed size: [`SensorSample::ENCODED_LEN`] bytes on the wire, whatever the values (the
/// integers are fixed-width, so the payload the channel model sees does not grow with
/// `seq`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorSample {
    /// Sequence number of the sample, counted from 0 for the run, +1 per sample taken
    /// (a sample the channel drops leaves a gap), dimensionless.
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// Simulation time at which the state was measured, ns.
    #[serde(with = "postcard::fixint::le")]
    pub t_sample_ns: u64,
    /// η = [x, y, z], NED position, m.
    pub eta: [f64; 3],
    /// ζ = [φ, θ, ψ], ZYX Euler angles, rad.
    pub zeta: [f64; 3],
    /// ϖ = [u, v, w, p, q, r], body velocities, m/s (u, v, w) and rad/s (p, q, r).
    pub varpi: [f64; 6],
}

const ETA: [&str; 3] = ["eta[0]", "eta[1]", "eta[2]"];
const ZETA: [&str; 3] = ["zeta[0]", "zeta[1]", "zeta[2]"];
const VARPI: [&str; 6] = [
    "varpi[0]", "varpi[1]", "varpi[2]", "varpi[3]", "varpi[4]", "varpi[5]",
];
const TAU: [&str; 3] = ["tau[0]", "tau[1]", "tau[2]"];

fn check_finite(
    message: &'static str,
    names: &[&'static str],
    values: &[f64],
) -> Result<(), WireError> {
    match names.iter().zip(values).find(|(_, v)| !v.is_finite()) {
        Some((field, _)) => Err(WireError::NonFinite { message, field }),
        None => Ok(()),
    }
}

impl SensorSample {
    /// Bytes on the wire, version byte included: 1 + 8 + 8 + 12 × 8 = 113.
    pub const ENCODED_LEN: usize = 1 + 8 + 8 + 12 * 8;

    /// The modelled payload of a sample with the state encoded as `encoding`, bytes: what
    /// the channel model charges (113 for f64, 65 for f32). The Zenoh frame always carries
    /// f64 values, already rounded to f32 for an f32 link ([`quantised`](Self::quantised)),
    /// so the controller sees exactly what the modem would have delivered.
    pub fn modelled_len(encoding: crate::config::Encoding) -> usize {
        match encoding {
            crate::config::Encoding::F64 => Self::ENCODED_LEN,
            crate::config::Encoding::F32 => 1 + 8 + 8 + 12 * 4,
        }
    }

    /// This sample with its state values rounded to `encoding` (f32: to the nearest
    /// single-precision value; f64: unchanged).
    pub fn quantised(mut self, encoding: crate::config::Encoding) -> Self {
        if encoding == crate::config::Encoding::F32 {
            let q = |v: &mut f64| *v = f64::from(*v as f32);
            self.eta.iter_mut().for_each(q);
            self.zeta.iter_mut().for_each(q);
            self.varpi.iter_mut().for_each(q);
        }
        self
    }

    /// The sample numbered `seq` of `state`, measured at `t_sample`.
    pub fn new(seq: u64, t_sample: SimTime, state: &VehicleState) -> Self {
        Self {
            seq,
            t_sample_ns: t_sample.as_nanos(),
            eta: state.eta.into(),
            zeta: state.zeta.into(),
            varpi: state.varpi.into(),
        }
    }

    /// The measurement time.
    pub fn t_sample(&self) -> SimTime {
        SimTime::from_nanos(self.t_sample_ns)
    }

    /// The measured state.
    pub fn state(&self) -> VehicleState {
        VehicleState {
            eta: Vector3::from(self.eta),
            zeta: Vector3::from(self.zeta),
            varpi: Vector6::from(self.varpi),
        }
    }
}

impl From<SensorSample> for VehicleState {
    fn from(s: SensorSample) -> Self {
        s.state()
    }
}

impl From<&SensorSample> for VehicleState {
    fn from(s: &SensorSample) -> Self {
        s.state()
    }
}

impl sealed::Sealed for SensorSample {}

impl WireMessage for SensorSample {
    const NAME: &'static str = "SensorSample";

    /// Every float finite.
    fn check(&self) -> Result<(), WireError> {
        check_finite(Self::NAME, &ETA, &self.eta)?;
        check_finite(Self::NAME, &ZETA, &self.zeta)?;
        check_finite(Self::NAME, &VARPI, &self.varpi)
    }
}

/// One actuator command, controller → plant, on
/// [`Keys::actuator`](crate::keys::Keys::actuator): τ = [τX, τM, τN] to hold from its
/// arrival at the plant until the next command arrives.
///
/// Fixed size: [`ActuatorCommand::ENCODED_LEN`] bytes on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorCommand {
    /// Sequence number of the command, counted from 0 for the run, +1 per command sent,
    /// dimensionless.
    #[serde(with = "postcard::fixint::le")]
    pub seq: u64,
    /// Simulation time at which the controller sent the command, ns.
    #[serde(with = "postcard::fixint::le")]
    pub t_sent_ns: u64,
    /// [τX (surge force, N), τM (pitch moment, N m), τN (yaw moment, N m)].
    pub tau: [f64; 3],
}

impl ActuatorCommand {
    /// Bytes on the wire, version byte included: 1 + 8 + 8 + 3 × 8 = 41.
    pub const ENCODED_LEN: usize = 1 + 8 + 8 + 3 * 8;

    /// Command number `seq`, sending `u` at `t_sent`.
    pub fn new(seq: u64, t_sent: SimTime, u: &Actuation) -> Self {
        Self {
            seq,
            t_sent_ns: t_sent.as_nanos(),
            tau: [u.tau_x_n, u.tau_m_nm, u.tau_n_nm],
        }
    }

    /// The send time.
    pub fn t_sent(&self) -> SimTime {
        SimTime::from_nanos(self.t_sent_ns)
    }

    /// The commanded input.
    pub fn actuation(&self) -> Actuation {
        Actuation {
            tau_x_n: self.tau[0],
            tau_m_nm: self.tau[1],
            tau_n_nm: self.tau[2],
        }
    }
}

impl From<ActuatorCommand> for Actuation {
    fn from(c: ActuatorCommand) -> Self {
        c.actuation()
    }
}

impl From<&ActuatorCommand> for Actuation {
    fn from(c: &ActuatorCommand) -> Self {
        c.actuation()
    }
}

impl sealed::Sealed for ActuatorCommand {}

impl WireMessage for ActuatorCommand {
    const NAME: &'static str = "ActuatorCommand";

    /// Every float finite.
    fn check(&self) -> Result<(), WireError> {
        check_finite(Self::NAME, &TAU, &self.tau)
    }
}
