//! Resolving `[medium]` against the two links: the TDMA slots (given or derived), and the
//! channel model of each link on the scenario's medium.

use super::{FieldError, LinkId, Scenario, TrimConfig};
use crate::channel::medium::{GUARD_RANGE, SLOT_RANGE};
use crate::channel::{
    AcousticLink, Direction, LinkConfig, MacConfig, MediumConfig, Path, Propagation, TdmaSchedule,
    TrackPoint,
};
use crate::time::SimTime;

/// The scenario's medium, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Medium {
    /// Two independent links.
    Independent,
    /// A half-duplex pair under TDMA with these slots.
    Tdma(TdmaSchedule),
    /// A half-duplex pair under ALOHA.
    Aloha,
}

impl LinkId {
    /// The direction of the pair this link carries.
    pub fn direction(self) -> Direction {
        match self {
            LinkId::Sensor => Direction::Sensor,
            LinkId::Actuator => Direction::Actuator,
        }
    }

    /// `sensor` or `actuator`.
    pub fn as_str(self) -> &'static str {
        match self {
            LinkId::Sensor => "sensor",
            LinkId::Actuator => "actuator",
        }
    }
}

fn secs(field: &str, x: f64) -> Result<SimTime, FieldError> {
    if !SLOT_RANGE.contains(x) {
        return Err(FieldError {
            field: field.into(),
            message: format!("must be {} s, got {x}", SLOT_RANGE.phrase()),
        });
    }
    SimTime::from_secs_f64(x).ok_or_else(|| FieldError {
        field: field.into(),
        message: format!("must be a time in s, got {x}"),
    })
}

impl Scenario {
    /// The modelled payload of one message on `id`, bytes.
    ///
    /// With `controller.compensation.kind = "predictor"` the sensor link carries a report
    /// (the sample plus 20 bytes: the packet playing, the receipt mask, the fin and
    /// propeller positions) and the actuator link a packet of H commands
    /// ([`crate::packet`]).
    pub fn payload_bytes(&self, id: LinkId) -> usize {
        let predictive = self.is_predictive();
        match id {
            LinkId::Sensor if predictive => {
                self.sensor.payload_bytes()
                    + crate::packet::SensorReport::EXTRA_BYTES
                    + self.sensor.estimator.extra_bytes()
                    + self
                        .initial
                        .trim
                        .as_ref()
                        .map_or(0, |_| TrimConfig::REPORT_BYTES)
                    + self
                        .controller
                        .compensation
                        .tracking
                        .as_ref()
                        .map_or(0, |_| crate::packet::Corrections::BYTES)
            }
            LinkId::Sensor => self.sensor.payload_bytes(),
            LinkId::Actuator if predictive => {
                let comp = &self.controller.compensation;
                crate::packet::CommandPacket::bytes_for(comp.commands)
                    + comp
                        .tracking
                        .as_ref()
                        .map_or(0, |_| crate::packet::PlanAnchor::BYTES)
            }
            LinkId::Actuator => crate::wire::ActuatorCommand::ENCODED_LEN,
        }
    }

    /// True with `controller.compensation.kind = "predictor"`.
    pub fn is_predictive(&self) -> bool {
        self.controller.compensation.mode == crate::controller_model::CompensationMode::Predictive
    }

    /// The link of `id` alone, off any medium, seeded for this scenario, with its
    /// resolved configuration.
    fn bare_link(&self, id: LinkId) -> Result<(LinkConfig, AcousticLink), FieldError> {
        let field = format!("links.{}", id.as_str());
        let cfg = self.link(id)?;
        let link = AcousticLink::new(&cfg, self.link_seed(id)).map_err(|e| FieldError {
            field,
            message: e.to_string(),
        })?;
        Ok((cfg, link))
    }

    /// What a TDMA slot of direction `id` must hold: one message's airtime plus the link's
    /// propagation and jitter bound (the least slot [`medium`](Self::medium) accepts).
    ///
    /// # Errors
    /// The link's, naming `links.<id>`.
    pub fn slot_need(&self, id: LinkId) -> Result<SimTime, FieldError> {
        let (_, link) = self.bare_link(id)?;
        Ok(link.airtime(self.payload_bytes(id)) + link.reception_tail())
    }

    /// The scenario's medium with its TDMA slots, validated: a given slot must hold one
    /// message of its direction (airtime + propagation + jitter bound); a derived one is
    /// exactly that plus the guard. With `kind = "predictor"` a derived slot is rounded up
    /// to a whole number of samples, and a given one must be one, so that every slot
    /// starts on a sample.
    pub fn medium(&self) -> Result<Medium, FieldError> {
        let mac = match &self.medium {
            MediumConfig::Independent {} => return Ok(Medium::Independent),
            MediumConfig::HalfDuplexPair { mac } => mac,
        };
        let (guard_s, given, offset_s, cycle_s) = match mac {
            MacConfig::Aloha {} => return Ok(Medium::Aloha),
            MacConfig::Tdma {
                guard_s,
                sensor_slot_s,
                actuator_slot_s,
                offset_s,
                cycle_s,
            } => (
                *guard_s,
                [*sensor_slot_s, *actuator_slot_s],
                *offset_s,
                *cycle_s,
            ),
        };
        if !GUARD_RANGE.contains(guard_s) {
            return Err(FieldError {
                field: "medium.mac.guard_s".into(),
                message: format!("must be {} s, got {guard_s}", GUARD_RANGE.phrase()),
            });
        }
        let guard = SimTime::from_secs_f64(guard_s).unwrap_or(SimTime::ZERO);
        let ts = self.time.sample().as_nanos().max(1);
        let predictive = self.is_predictive();
        let mut slots = [SimTime::ZERO; 2];
        for (k, id) in [LinkId::Sensor, LinkId::Actuator].into_iter().enumerate() {
            let (_, link) = self.bare_link(id)?;
            let bytes = self.payload_bytes(id);
            let air = link.airtime(bytes);
            let tail = link.reception_tail();
            let need = air + tail;
            let field = format!("medium.mac.{}_slot_s", id.as_str());
            slots[k] = match given[k] {
                None if predictive => {
                    SimTime::from_nanos((need + guard).as_nanos().div_ceil(ts) * ts)
                }
                None => need + guard,
                Some(x) => {
                    let slot = secs(&field, x)?;
                    if slot < need {
                        return Err(FieldError {
                            field,
                            message: format!(
                                "must hold one {} message: at least its airtime {:.4} s ({bytes} bytes) + \
                                 propagation and jitter bound {:.4} s = {:.4} s, got {x} s",
                                id.as_str(),
                                air.as_secs_f64(),
                                tail.as_secs_f64(),
                                need.as_secs_f64()
                            ),
                        });
                    }
                    if predictive && !slot.as_nanos().is_multiple_of(ts) {
                        return Err(FieldError {
                            field,
                            message: format!(
                                "must be a whole number of samples (time.sample_s = {} s) with \
                                 controller.compensation.kind = \"predictor\", got {x} s",
                                self.time.sample_s
                            ),
                        });
                    }
                    slot
                }
            };
        }
        let pair = TdmaSchedule::new(slots[0], slots[1]);
        if offset_s.is_none() && cycle_s.is_none() {
            return Ok(Medium::Tdma(pair));
        }
        let on_grid = |field: &str, t: SimTime, x: f64| -> Result<SimTime, FieldError> {
            if predictive && !t.as_nanos().is_multiple_of(ts) {
                return Err(FieldError {
                    field: field.into(),
                    message: format!(
                        "must be a whole number of samples (time.sample_s = {} s) with \
                         controller.compensation.kind = \"predictor\", got {x} s",
                        self.time.sample_s
                    ),
                });
            }
            Ok(t)
        };
        let offset = match offset_s {
            None => SimTime::ZERO,
            Some(x) if GUARD_RANGE.contains(x) => on_grid(
                "medium.mac.offset_s",
                SimTime::from_secs_f64(x).unwrap_or(SimTime::ZERO),
                x,
            )?,
            Some(x) => {
                return Err(FieldError {
                    field: "medium.mac.offset_s".into(),
                    message: format!("must be {} s, got {x}", GUARD_RANGE.phrase()),
                })
            }
        };
        let cycle = match cycle_s {
            None => offset + pair.cycle(),
            Some(x) => on_grid("medium.mac.cycle_s", secs("medium.mac.cycle_s", x)?, x)?,
        };
        pair.in_cycle(offset, cycle)
            .map(Medium::Tdma)
            .ok_or_else(|| FieldError {
                field: "medium.mac.cycle_s".into(),
                message: format!(
                    "must hold both slots, {:.4} s + {:.4} s = {:.4} s, and be longer than the \
                     offset {:.4} s, got {:.4} s",
                    slots[0].as_secs_f64(),
                    slots[1].as_secs_f64(),
                    pair.cycle().as_secs_f64(),
                    offset.as_secs_f64(),
                    cycle.as_secs_f64()
                ),
            })
    }

    /// The channel model of link `id` on the scenario's medium (gated by its TDMA slot, or
    /// deciding deafness on an ALOHA pair), seeded for this scenario.
    pub fn link_model(&self, id: LinkId) -> Result<AcousticLink, FieldError> {
        let (cfg, link) = self.bare_link(id)?;
        let mut link = link.with_water(self.water);
        if let (
            Propagation::Geometry {
                sound_speed_m_s, ..
            },
            Some(station),
        ) = (cfg.propagation, self.station)
        {
            let first = TrackPoint::of_modem(
                SimTime::ZERO,
                &self.initial_state(),
                &self.vehicle.modem_offset_m,
            );
            link = link.with_path(Path::new(id.direction(), station, sound_speed_m_s, first));
        }
        Ok(match self.medium()? {
            Medium::Independent => link,
            Medium::Aloha => link.with_deafness(),
            Medium::Tdma(tdma) => {
                let gate = tdma.gate(id.direction(), link.reception_tail());
                let link = link.with_tdma(gate);
                // With the geometry a reception can outlast its slot (the vehicle went
                // farther than the slot's design range) and overlap the receiver's own next
                // transmission: decided as on an ALOHA pair, it is then lost as deaf.
                if link.has_path() {
                    link.with_deafness()
                } else {
                    link
                }
            }
        })
    }

    /// Links named `preset = "ideal"` that are not ideal: their own `propagation` or `phy`
    /// (kept when only the preset is replaced, e.g. `--set links.sensor.preset='"ideal"'` on a
    /// scenario whose link has a geometry) still gives them a delay or a loss. One message
    /// per such link, naming it and the way to an ideal link.
    pub fn link_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (name, spec) in [
            ("links.sensor", &self.links.sensor),
            ("links.actuator", &self.links.actuator),
        ] {
            if spec.preset.as_deref() != Some("ideal") {
                continue;
            }
            let own: Vec<&str> = [
                spec.propagation.is_some().then_some("propagation"),
                spec.phy.is_some().then_some("phy"),
            ]
            .into_iter()
            .flatten()
            .collect();
            if !own.is_empty() {
                out.push(format!(
                    "{name}: preset \"ideal\" with its own {} is not an ideal link (its delay or loss come from {}); write {name} = {{ preset = \"ideal\" }} for one",
                    own.join(" and "),
                    if own.len() > 1 { "them" } else { "it" },
                ));
            }
        }
        out
    }

    /// Where the reference path takes the vehicle farther from the station than a link's
    /// TDMA slot was sized for: a message per link whose delay comes from the geometry,
    /// naming the farthest range on the path (sampled every 0.5 s) and the largest range
    /// whose reception still ends inside its slot (the slot minus the message's airtime and
    /// the jitter bound, times the speed of sound). Beyond it receptions overrun their
    /// slot, which the run counts (`slot_overruns`). Empty off TDMA or without a geometry.
    pub fn geometry_warnings(&self) -> Vec<String> {
        let (Some(station), Ok(Medium::Tdma(tdma))) = (&self.station, self.medium()) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for id in [LinkId::Sensor, LinkId::Actuator] {
            let Ok((cfg, link)) = self.bare_link(id) else {
                continue;
            };
            let Propagation::Geometry {
                sound_speed_m_s, ..
            } = cfg.propagation
            else {
                continue;
            };
            let slot = match id {
                LinkId::Sensor => tdma.sensor_slot,
                LinkId::Actuator => tdma.actuator_slot,
            };
            let jitter = link
                .reception_tail()
                .saturating_sub(link.propagation_delay());
            let room = slot
                .saturating_sub(link.airtime(self.payload_bytes(id)))
                .saturating_sub(jitter);
            let max_range = room.as_secs_f64() * sound_speed_m_s;
            let (mut far, mut at) = (0.0_f64, 0.0);
            let mut t = 0.0;
            while t <= self.time.horizon_s {
                let d = (self.reference.at(t).eta_d - station.at(t)).norm();
                if d > far {
                    (far, at) = (d, t);
                }
                t += 0.5;
            }
            if far > max_range {
                out.push(format!(
                    "links.{}: the reference path reaches {far:.0} m from the station (t = {at:.1} s), \
                     but a reception ends inside its {:.3} s slot only up to {max_range:.0} m: \
                     receptions will overrun their slot (counted as slot_overruns); \
                     raise propagation.design_range_m or medium.mac.guard_s",
                    id.as_str(),
                    slot.as_secs_f64()
                ));
            }
        }
        out
    }
}
