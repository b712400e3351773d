//! Named link presets from published modem figures.
//!
//! Line numbers refer to `shared/channel-facts.md`. Common choices, where the facts give
//! nothing, are the same for every modem preset and err on the optimistic side (so a
//! triggering rule that does not fit a preset will not fit the real modem either):
//!
//! - range 1 km at 1500 m/s, a one-way delay of 0.667 s (lines 7 and 15); the range is a
//!   scenario choice, so override `propagation` for another one;
//! - no guard/preamble time and no header bytes beyond what the cited frame sizes or
//!   throughput already include (the facts give no numbers for them);
//! - keep-latest queueing: for control commands and state samples only the newest matters;
//! - no jitter and no loss (combine with `loss` from [`Preset::DesertGe`] or a Bernoulli
//!   `p` to study loss);
//! - modem power (TX, RX, idle) from the "Energy" facts (lines 73–79): the WHOI
//!   Micro-Modem's 50 / 0.158 / 0.158 W (ns-3's `AcousticModemEnergyModel` defaults) and
//!   the EvoLogics S2CR 18/34's 2.8 / 1.3 / 0.0025 W. A preset whose modem has no
//!   published figure there says which one it borrows; `ideal` is no modem and has none.

use super::config::{Jitter, LinkConfig, LossModel, ModemPower, Propagation, QueuePolicy};
use super::phy::{ErrorModel, Fading, Modulation, PhyConfig};
use super::ChannelError;
use serde::{Deserialize, Serialize};

/// Range used by the modem presets, metres.
pub const PRESET_RANGE_M: f64 = 1000.0;

/// The WHOI Micro-Modem as ns-3's `AcousticModemEnergyModel` models it: TX 50 W,
/// RX 0.158 W, idle 0.158 W (`shared/channel-facts.md` lines 74–75).
pub const WHOI_POWER: ModemPower = ModemPower {
    tx_w: 50.0,
    rx_w: 0.158,
    idle_w: 0.158,
};

/// The EvoLogics S2CR 18/34 from its datasheet: TX 2.8 W, RX 1.3 W, idle 2.5 mW
/// (`shared/channel-facts.md` lines 76–77).
pub const EVOLOGICS_POWER: ModemPower = ModemPower {
    tx_w: 2.8,
    rx_w: 1.3,
    idle_w: 0.0025,
};

fn one_km() -> Propagation {
    Propagation::Range {
        range_m: PRESET_RANGE_M,
        sound_speed_m_s: super::config::DEFAULT_SOUND_SPEED_M_S,
    }
}

/// A named link configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Preset {
    /// `ideal`: zero delay, unlimited rate, no framing, unbounded FIFO, no loss. The
    /// baseline with no channel at all (lookahead 0).
    #[serde(rename = "ideal")]
    Ideal,
    /// `whoi-fsk80`: WHOI Micro-Modem rate 0, FH-FSK at 80 bps, one 32-byte frame per
    /// packet, about 3.2 s on the air (`shared/channel-facts.md` lines 28–30). Packets are
    /// padded to 32 bytes and carry at most 32, so 3.2 s exactly per packet; a 40-byte
    /// message takes two packets (6.4 s). 1 km range. Power: [`WHOI_POWER`].
    #[serde(rename = "whoi-fsk80")]
    WhoiFsk80,
    /// `whoi-psk5000`: WHOI Micro-Modem highest PSK rate, about 5000 bps, with rate 5's
    /// 8 frames × 256 bytes per packet (`shared/channel-facts.md` lines 28, 32–34). Packets
    /// are padded to one 256-byte frame (0.41 s) and carry at most 2048 bytes (3.28 s);
    /// padding to a whole number of frames is not modelled. 1 km range. Power:
    /// [`WHOI_POWER`].
    #[serde(rename = "whoi-psk5000")]
    WhoiPsk5000,
    /// `nanomodem`: Newcastle Nanomodem v3 at its ~463 bps throughput (640 bps raw), at
    /// most 64 bytes per message (`shared/channel-facts.md` lines 36–37). The throughput
    /// figure already nets out the modem's own overhead, so no header bytes are added;
    /// larger messages are split into 64-byte packets. 1 km range (it reaches over 2 km).
    /// Power: none is published in the facts; it borrows the EvoLogics S2CR's
    /// ([`EVOLOGICS_POWER`]), the other low-power modem.
    #[serde(rename = "nanomodem")]
    Nanomodem,
    /// `sonardyne-9000`: Sonardyne Modem 6 at its fastest setting, 9000 bps
    /// (`shared/channel-facts.md` line 35). The facts give no frame structure, so none is
    /// modelled: airtime is payload bits ÷ 9000 (a lower bound). 1 km range. Power: none
    /// is published in the facts; it borrows the WHOI Micro-Modem's ([`WHOI_POWER`]), the
    /// other long-range modem.
    #[serde(rename = "sonardyne-9000")]
    Sonardyne9000,
    /// `evologics-s2cr`: EvoLogics S2CR 18/34 at 10 kbit/s over 1 km, 18–34 kHz, with its
    /// datasheet power ([`EVOLOGICS_POWER`]; `shared/channel-facts.md` lines 76–77). The
    /// facts give no frame structure, so none is modelled (airtime is payload bits ÷
    /// 10,000, a lower bound).
    #[serde(rename = "evologics-s2cr")]
    EvologicsS2cr,
    /// `desert-ge`: DESERT Underwater's illustrative Gilbert–Elliott loss
    /// (`shared/channel-facts.md` lines 45–51): p_gb = 0.2 (of 0.17–0.25), p_bg = 0.10
    /// (bad bursts of ~10 packets), success 0.97 good (loss 0.03) and 0.59 bad (loss 0.41,
    /// mid of success 0.46–0.72). π_bad = 2/3, mean loss ≈ 28.3% (facts: 20–40%). On a
    /// 1 km delay with unlimited rate, so it isolates bursty loss from airtime. Power: the
    /// WHOI Micro-Modem's ([`WHOI_POWER`], ns-3's default; with zero airtime it spends
    /// nothing).
    #[serde(rename = "desert-ge")]
    DesertGe,
}

impl Preset {
    /// Every preset, in [`preset_names`] order.
    pub const ALL: [Preset; 7] = [
        Preset::Ideal,
        Preset::WhoiFsk80,
        Preset::WhoiPsk5000,
        Preset::Nanomodem,
        Preset::Sonardyne9000,
        Preset::EvologicsS2cr,
        Preset::DesertGe,
    ];

    /// The preset's name, as used in configs.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Ideal => "ideal",
            Preset::WhoiFsk80 => "whoi-fsk80",
            Preset::WhoiPsk5000 => "whoi-psk5000",
            Preset::Nanomodem => "nanomodem",
            Preset::Sonardyne9000 => "sonardyne-9000",
            Preset::EvologicsS2cr => "evologics-s2cr",
            Preset::DesertGe => "desert-ge",
        }
    }

    /// The preset called `name`.
    pub fn from_name(name: &str) -> Result<Preset, ChannelError> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| ChannelError::UnknownPreset {
                name: name.to_string(),
                known: PRESET_NAMES.join(", "),
            })
    }

    /// The preset's modem for the physical layer, used when a scenario switches it on
    /// (`[links.*] phy = {}`); the preset's [`config`](Self::config) alone has none, so a
    /// preset's loss stays what it was. From `shared/channel-facts.md`, "The physical
    /// layer" and "Link budgets": the WHOI Micro-Modem class at 185 dB re 1 µPa at 1 m on a
    /// 25 kHz carrier with 5 kHz of band (BPSK for its PSK rates, non-coherent FSK for
    /// FH-FSK), the Nanomodem v3 at 168 dB, 28 kHz, 8 kHz, BPSK. The facts give no source
    /// level for the Sonardyne Modem 6 or the EvoLogics S2CR: both borrow the WHOI class's
    /// 185 dB and BPSK; the S2CR keeps its own 18–34 kHz band (26 kHz, 16 kHz), the
    /// Sonardyne the WHOI's band. `ideal` and `desert-ge` are no modem: `None`.
    pub fn phy(self) -> Option<PhyConfig> {
        let modem = |source_level_db, carrier_khz, bandwidth_khz, modulation| PhyConfig {
            source_level_db,
            carrier_khz,
            bandwidth_khz,
            error: ErrorModel::Modulated { modulation },
            fading: Fading::None,
        };
        match self {
            Preset::Ideal | Preset::DesertGe => None,
            Preset::WhoiFsk80 => Some(modem(185.0, 25.0, 5.0, Modulation::Fsk)),
            Preset::WhoiPsk5000 | Preset::Sonardyne9000 => {
                Some(modem(185.0, 25.0, 5.0, Modulation::Bpsk))
            }
            Preset::Nanomodem => Some(modem(168.0, 28.0, 8.0, Modulation::Bpsk)),
            Preset::EvologicsS2cr => Some(modem(185.0, 26.0, 16.0, Modulation::Bpsk)),
        }
    }

    /// The preset's link configuration.
    pub fn config(self) -> LinkConfig {
        let modem =
            |bitrate: f64, min_frame: usize, max_payload: Option<usize>, power| LinkConfig {
                propagation: one_km(),
                bitrate_bps: Some(bitrate),
                frame_overhead_bytes: 0,
                min_frame_bytes: min_frame,
                max_payload_bytes: max_payload,
                guard_s: 0.0,
                queue: QueuePolicy::KeepLatest,
                jitter: Jitter::None,
                loss: LossModel::None,
                power: Some(power),
                phy: None,
            };
        match self {
            Preset::Ideal => LinkConfig::default(),
            Preset::WhoiFsk80 => modem(80.0, 32, Some(32), WHOI_POWER),
            Preset::WhoiPsk5000 => modem(5000.0, 256, Some(8 * 256), WHOI_POWER),
            Preset::Nanomodem => modem(463.0, 0, Some(64), EVOLOGICS_POWER),
            Preset::Sonardyne9000 => modem(9000.0, 0, None, WHOI_POWER),
            Preset::EvologicsS2cr => modem(10_000.0, 0, None, EVOLOGICS_POWER),
            Preset::DesertGe => LinkConfig {
                propagation: one_km(),
                power: Some(WHOI_POWER),
                loss: LossModel::GilbertElliott {
                    p_gb: 0.2,
                    p_bg: 0.1,
                    loss_good: 0.03,
                    loss_bad: 0.41,
                },
                ..LinkConfig::default()
            },
        }
    }
}

const PRESET_NAMES: [&str; 7] = [
    "ideal",
    "whoi-fsk80",
    "whoi-psk5000",
    "nanomodem",
    "sonardyne-9000",
    "evologics-s2cr",
    "desert-ge",
];

/// The names [`preset`] accepts.
pub fn preset_names() -> &'static [&'static str] {
    &PRESET_NAMES
}

/// The link configuration of the preset called `name` (see [`Preset`] for each one's
/// numbers and sources).
pub fn preset(name: &str) -> Result<LinkConfig, ChannelError> {
    Preset::from_name(name).map(Preset::config)
}
