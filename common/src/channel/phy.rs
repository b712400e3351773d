//! The physical layer: from geometry to a lost message, as pure functions.
//!
//! The chain is ns-3 UAN's (`shared/channel-facts.md`, "The physical layer: from geometry to
//! a lost message"), one small function per model:
//!
//! 1. **Transmission loss** ([`transmission_loss_db`], ns-3 `UanPropModelThorp`):
//!    TL(d, f) = k · 10 log10(d) + (d / 1000) · α(f) dB, with Thorp's absorption α(f) in dB/km
//!    ([`thorp_db_per_km`]) and the spreading factor k (1.5, practical spreading).
//! 2. **Received level** RL = SL − TL, dB re 1 µPa.
//! 3. **Ambient noise** ([`noise_psd_db`], ns-3 `UanNoiseModelDefault`; Urick, Stojanovic
//!    2007): turbulence, shipping, wind and thermal densities summed in linear power, then
//!    taken over the modem's band ([`noise_in_band_db`]): integrated, or ns-3's
//!    psd(fc) + 10 log10(B_Hz) ([`NoiseBand`]).
//! 4. **SNR** = RL − noise in band (the caller subtracts interference for a SINR; with
//!    [`Fading::Rayleigh`] it adds [`rayleigh_gain_db`] of its own uniform draw).
//! 5. **PER** ([`per`], ns-3 `UanPhyPerGenDefault` and `UanPhyPerCommonModes`): a threshold
//!    on the SINR, or a bit-error rate ([`ber`]) at Eb/N0 = SINR + 10 log10(B / R) and
//!    PER = 1 − (1 − BER)^bits.
//!
//! Nothing here draws a random number, reads a clock or does I/O; [`budget`] runs the chain
//! for one message at one range.
//!
//! ```
//! use murmur_common::channel::phy::{budget, transmission_loss_db, PhyConfig, WaterConfig};
//!
//! // At 25 kHz with practical spreading, about 51 dB are lost over the first kilometre.
//! let tl = transmission_loss_db(1000.0, 25.0, 1.5);
//! assert!((tl - 51.1).abs() < 0.05);
//! // 185 dB, 25 kHz, 5 kHz band, 5000 bps, one 256-byte frame at 8 km in a 1 m/s wind.
//! let b = budget(&PhyConfig::default(), &WaterConfig::default(), 8000.0, Some(5000.0), 2048);
//! assert!((b.snr_db - 11.2).abs() < 0.1 && b.per < 1e-3);
//! ```

use super::config::{check_f64, field};
use super::ChannelError;
use crate::config::Range;
use serde::{Deserialize, Serialize};

/// A source level, dB re 1 µPa at 1 m: `[0, 250]`.
pub const SOURCE_LEVEL_RANGE: Range = Range::closed(0.0, 250.0);
/// A carrier frequency, kHz: `[1, 100]`.
pub const CARRIER_RANGE: Range = Range::closed(1.0, 100.0);
/// A bandwidth, kHz: `(0, 100]` (and at most the carrier, so the band stays above 0 Hz).
pub const BANDWIDTH_RANGE: Range = Range::open_closed(0.0, 100.0);
/// A wind speed, m/s: `[0, 50]`.
pub const WIND_RANGE: Range = Range::closed(0.0, 50.0);
/// The shipping activity factor: `[0, 1]`.
pub const SHIPPING_RANGE: Range = Range::PROBABILITY;
/// The geometric spreading factor k: `[1, 2]` (cylindrical to spherical).
pub const SPREADING_RANGE: Range = Range::closed(1.0, 2.0);
/// A threshold SINR, dB: any finite value.
pub const THRESHOLD_RANGE: Range = Range::FINITE;

/// The default source level, dB re 1 µPa at 1 m (WHOI Micro-Modem class; ns-3 uses 190).
pub const DEFAULT_SOURCE_LEVEL_DB: f64 = 185.0;
/// The default carrier, kHz (the WHOI Micro-Modem's PSK band).
pub const DEFAULT_CARRIER_KHZ: f64 = 25.0;
/// The default bandwidth, kHz.
pub const DEFAULT_BANDWIDTH_KHZ: f64 = 5.0;
/// The default threshold SINR, dB (ns-3 `UanPhyPerGenDefault`).
pub const DEFAULT_THRESHOLD_DB: f64 = 8.0;
/// The default wind speed, m/s (ns-3 `UanNoiseModelDefault`).
pub const DEFAULT_WIND_M_S: f64 = 1.0;
/// The default spreading factor (practical spreading).
pub const DEFAULT_SPREADING_K: f64 = 1.5;

/// Simpson intervals over the band: the integral is within 1e-4 dB of one with 200 000
/// intervals for every band [`PhyConfig::validate`] accepts (the PSD is smooth in f).
const SIMPSON_INTERVALS: usize = 64;

/// The smallest positive uniform draw of a 53-bit generator, 2⁻⁵³: the floor of
/// [`rayleigh_gain_db`]'s argument (and 1 − it the ceiling).
const MIN_DRAW: f64 = 1.0 / 9_007_199_254_740_992.0;

/// A modem's physical layer: source level, carrier, band, error model and fading.
///
/// Every field has a default (185 dB, 25 kHz, 5 kHz, BPSK, no fading), so an empty table
/// is valid. Unknown keys are rejected. In TOML:
///
/// ```toml
/// source_level_db = 185.0
/// carrier_khz = 25.0
/// bandwidth_khz = 5.0
/// error = { kind = "bpsk" }   # or "qpsk", "fsk", or { kind = "threshold", sinr_db = 8.0 }
/// fading = { kind = "none" }  # or { kind = "rayleigh" }
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PhyConfig {
    /// Source level, dB re 1 µPa at 1 m (ns-3's UanPhyGen default is 190).
    #[schemars(extend("x-range" = SOURCE_LEVEL_RANGE))]
    pub source_level_db: f64,
    /// Carrier (centre) frequency, kHz.
    #[schemars(extend("x-range" = CARRIER_RANGE))]
    pub carrier_khz: f64,
    /// Bandwidth, kHz; at most `carrier_khz`.
    #[schemars(extend("x-range" = BANDWIDTH_RANGE))]
    pub bandwidth_khz: f64,
    /// How the SINR decides a packet's loss.
    pub error: ErrorModel,
    /// Per-packet fading on top of the mean SNR.
    pub fading: Fading,
}

impl Default for PhyConfig {
    /// 185 dB re 1 µPa at 1 m, 25 kHz, 5 kHz of band, BPSK, no fading.
    fn default() -> Self {
        PhyConfig {
            source_level_db: DEFAULT_SOURCE_LEVEL_DB,
            carrier_khz: DEFAULT_CARRIER_KHZ,
            bandwidth_khz: DEFAULT_BANDWIDTH_KHZ,
            error: ErrorModel::default(),
            fading: Fading::None,
        }
    }
}

impl PhyConfig {
    /// The bandwidth in Hz.
    pub fn bandwidth_hz(&self) -> f64 {
        self.bandwidth_khz * 1000.0
    }

    /// Checks every field. Errors name the field as `{prefix}.phy.{name}` (`phy.{name}` for
    /// an empty prefix), e.g. `links.uplink.phy.carrier_khz: must be in [1, 100], got 150`.
    pub fn validate(&self, prefix: &str) -> Result<(), ChannelError> {
        let p = field(prefix, "phy");
        check_f64(
            &p,
            "source_level_db",
            self.source_level_db,
            &SOURCE_LEVEL_RANGE,
        )?;
        check_f64(&p, "carrier_khz", self.carrier_khz, &CARRIER_RANGE)?;
        check_f64(&p, "bandwidth_khz", self.bandwidth_khz, &BANDWIDTH_RANGE)?;
        if self.bandwidth_khz > self.carrier_khz {
            return Err(ChannelError::InvalidField {
                field: field(&p, "bandwidth_khz"),
                expected: format!(
                    "must be at most carrier_khz ({} kHz), so the band [fc − B/2, fc + B/2] \
                     stays above 0 Hz",
                    self.carrier_khz
                ),
                got: format!("{}", self.bandwidth_khz),
            });
        }
        if let ErrorModel::Threshold { sinr_db } = self.error {
            check_f64(&p, "error.sinr_db", sinr_db, &THRESHOLD_RANGE)?;
        }
        Ok(())
    }
}

/// How the SINR decides whether a packet is lost.
///
/// In TOML a table tagged by `kind`: `{ kind = "threshold", sinr_db = 8.0 }`, or a
/// modulation's bit-error model `{ kind = "bpsk" }`, `"qpsk"`, `"fsk"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(from = "ErrorModelRepr", into = "ErrorModelRepr")]
pub enum ErrorModel {
    /// ns-3's `UanPhyPerGenDefault`: received if SINR ≥ `sinr_db`, lost otherwise.
    Threshold {
        /// The threshold, dB (default 8).
        sinr_db: f64,
    },
    /// Each bit is in error with [`ber`] of the modulation, independently.
    Modulated {
        /// The modulation.
        modulation: Modulation,
    },
}

impl Default for ErrorModel {
    /// BPSK.
    fn default() -> Self {
        ErrorModel::Modulated {
            modulation: Modulation::Bpsk,
        }
    }
}

/// A modulation's bit-error model (ns-3 `UanPhyPerCommonModes`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Modulation {
    /// Coherent BPSK: BER = ½ erfc(√(Eb/N0)).
    Bpsk,
    /// QPSK as ns-3 writes it: BER = ½ erfc(√(Eb/N0 / 2)).
    Qpsk,
    /// Non-coherent binary FSK: BER = ½ exp(−Eb/N0 / 2) (ns-3 uses ½ erfc(√(Eb/N0 / 2))).
    Fsk,
}

/// Per-packet fading on top of the mean SNR.
///
/// In TOML `{ kind = "none" }` or `{ kind = "rayleigh" }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(from = "FadingRepr", into = "FadingRepr")]
pub enum Fading {
    /// The SNR is the mean SNR.
    None,
    /// The instantaneous SNR is the mean SNR times an Exp(1) power gain, drawn once per
    /// packet by the caller ([`rayleigh_gain_db`]).
    Rayleigh,
}

/// Which noise power the band gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(from = "NoiseBandRepr", into = "NoiseBandRepr")]
pub enum NoiseBand {
    /// The density integrated over [fc − B/2, fc + B/2] in linear power (composite Simpson).
    Integrated,
    /// ns-3's approximation: the density at the carrier times the bandwidth,
    /// psd(fc) + 10 log10(B_Hz).
    Carrier,
}

/// The water: what the noise and the spreading depend on.
///
/// Every field has a default (ns-3's 1 m/s wind, no shipping, k = 1.5, integrated noise),
/// so an empty table is valid. Unknown keys are rejected. In TOML:
///
/// ```toml
/// wind_m_s = 1.0
/// shipping = 0.0
/// spreading_k = 1.5
/// noise_band = { kind = "integrated" }  # or { kind = "carrier" } (ns-3)
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct WaterConfig {
    /// Wind speed at the surface, m/s (raises the wind-driven noise).
    #[schemars(extend("x-range" = WIND_RANGE))]
    pub wind_m_s: f64,
    /// Shipping activity, 0 (none) to 1 (heavy).
    #[schemars(extend("x-range" = SHIPPING_RANGE))]
    pub shipping: f64,
    /// Geometric spreading factor k: 1 cylindrical, 1.5 practical, 2 spherical.
    #[schemars(extend("x-range" = SPREADING_RANGE))]
    pub spreading_k: f64,
    /// How the noise density is taken over the modem's band.
    pub noise_band: NoiseBand,
}

impl Default for WaterConfig {
    /// 1 m/s of wind, no shipping, practical spreading, integrated noise.
    fn default() -> Self {
        WaterConfig {
            wind_m_s: DEFAULT_WIND_M_S,
            shipping: 0.0,
            spreading_k: DEFAULT_SPREADING_K,
            noise_band: NoiseBand::Integrated,
        }
    }
}

impl WaterConfig {
    /// True for the default water (what a scenario without `[water]` gets).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field. Errors name the field as `{prefix}.water.{name}` (`water.{name}`
    /// for an empty prefix), e.g. `water.shipping: must be in [0, 1], got 1.5`.
    pub fn validate(&self, prefix: &str) -> Result<(), ChannelError> {
        let p = field(prefix, "water");
        check_f64(&p, "wind_m_s", self.wind_m_s, &WIND_RANGE)?;
        check_f64(&p, "shipping", self.shipping, &SHIPPING_RANGE)?;
        check_f64(&p, "spreading_k", self.spreading_k, &SPREADING_RANGE)?;
        Ok(())
    }
}

/// One message's link budget at one range (mean SNR, no fading, no interference).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Budget {
    /// The range, m.
    pub range_m: f64,
    /// Transmission loss, dB.
    pub tl_db: f64,
    /// Received level SL − TL, dB re 1 µPa.
    pub rl_db: f64,
    /// Noise power in the band, dB re 1 µPa².
    pub noise_db: f64,
    /// SNR = RL − noise, dB.
    pub snr_db: f64,
    /// Eb/N0 = SNR + 10 log10(B / R) (SNR with no bit rate), dB.
    pub ebn0_db: f64,
    /// Probability that the message's bits are not all received.
    pub per: f64,
}

/// Thorp absorption α(f), dB/km, f in kHz (ns-3 `UanPropModelThorp` form).
///
/// For f ≥ 0.4 kHz, α = 0.11 f²/(1+f²) + 44 f²/(4100+f²) + 2.75e−4 f² + 0.003; below,
/// α = 0.002 + 0.11 f²/(1+f²) + 0.011 f² (`shared/channel-facts.md`: 1.19 at 10 kHz,
/// 4.13 at 20 kHz, 6.10 at 25 kHz, 8.28 at 30 kHz).
pub fn thorp_db_per_km(f_khz: f64) -> f64 {
    let f2 = f_khz * f_khz;
    if f_khz >= 0.4 {
        0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
    } else {
        0.002 + 0.11 * f2 / (1.0 + f2) + 0.011 * f2
    }
}

/// Transmission loss TL(d, f) = k · 10 log10(d) + (d / 1000) · α(f), dB (ns-3
/// `UanPropModelThorp::GetPathLossDb`), d in metres, f in kHz, α from [`thorp_db_per_km`].
/// A range below 1 m counts as 1 m (the source level is defined at 1 m).
pub fn transmission_loss_db(range_m: f64, f_khz: f64, spreading_k: f64) -> f64 {
    let d = range_m.max(1.0);
    spreading_k * 10.0 * d.log10() + d / 1000.0 * thorp_db_per_km(f_khz)
}

/// The ambient noise power spectral density at f kHz (f > 0), dB re 1 µPa²/Hz: the four
/// parts of ns-3's `UanNoiseModelDefault` (Urick; Stojanovic 2007) summed in linear power:
///
/// - turbulence 17 − 30 log10 f,
/// - shipping 40 + 20 (s − 0.5) + 26 log10 f − 60 log10(f + 0.03), s ∈ [0, 1],
/// - wind 50 + 7.5 √w + 20 log10 f − 40 log10(f + 0.4), w in m/s,
/// - thermal −15 + 20 log10 f.
pub fn noise_psd_db(f_khz: f64, wind_m_s: f64, shipping: f64) -> f64 {
    10.0 * noise_psd_linear(f_khz, wind_m_s, shipping).log10()
}

/// [`noise_psd_db`] in linear power, µPa²/Hz.
fn noise_psd_linear(f_khz: f64, wind_m_s: f64, shipping: f64) -> f64 {
    let lf = f_khz.log10();
    let turbulence = 17.0 - 30.0 * lf;
    let ship = 40.0 + 20.0 * (shipping - 0.5) + 26.0 * lf - 60.0 * (f_khz + 0.03).log10();
    let wind = 50.0 + 7.5 * wind_m_s.sqrt() + 20.0 * lf - 40.0 * (f_khz + 0.4).log10();
    let thermal = -15.0 + 20.0 * lf;
    [turbulence, ship, wind, thermal]
        .iter()
        .map(|db| 10f64.powf(db / 10.0))
        .sum()
}

/// The noise power in the band [fc − B/2, fc + B/2], dB re 1 µPa², as `water.noise_band`
/// says: [`NoiseBand::Integrated`] integrates [`noise_psd_db`] in linear power (composite
/// Simpson, 64 intervals: within 1e−4 dB of a 200 000-interval integral on every band
/// [`PhyConfig::validate`] accepts); [`NoiseBand::Carrier`] is ns-3's psd(fc) + 10 log10(B_Hz).
/// The band must lie above 0 Hz (B ≤ 2 fc; validation asks B ≤ fc).
pub fn noise_in_band_db(carrier_khz: f64, bandwidth_khz: f64, water: &WaterConfig) -> f64 {
    let (w, s) = (water.wind_m_s, water.shipping);
    match water.noise_band {
        NoiseBand::Carrier => {
            noise_psd_db(carrier_khz, w, s) + 10.0 * (bandwidth_khz * 1000.0).log10()
        }
        NoiseBand::Integrated => {
            let lo = carrier_khz - bandwidth_khz / 2.0;
            let h = bandwidth_khz / SIMPSON_INTERVALS as f64;
            let sum: f64 = (0..=SIMPSON_INTERVALS)
                .map(|i| {
                    let weight = if i == 0 || i == SIMPSON_INTERVALS {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    weight * noise_psd_linear(lo + i as f64 * h, w, s)
                })
                .sum();
            // The step is in kHz; the density is per Hz.
            10.0 * (sum * h * 1000.0 / 3.0).log10()
        }
    }
}

/// The bit-error rate at Eb/N0 (linear) for a modulation (ns-3 `UanPhyPerCommonModes`):
/// BPSK ½ erfc(√x), QPSK ½ erfc(√(x/2)), non-coherent binary FSK ½ exp(−x/2).
/// A negative or NaN Eb/N0 counts as 0 (BER ½).
pub fn ber(modulation: Modulation, ebn0_linear: f64) -> f64 {
    let x = if ebn0_linear >= 0.0 { ebn0_linear } else { 0.0 };
    match modulation {
        Modulation::Bpsk => 0.5 * libm::erfc(x.sqrt()),
        Modulation::Qpsk => 0.5 * libm::erfc((x / 2.0).sqrt()),
        Modulation::Fsk => 0.5 * (-x / 2.0).exp(),
    }
}

/// The spreading gain 10 log10(B / R), dB; 0 dB with no bit rate, or when B or R is not
/// finite and positive.
fn spreading_gain_db(bandwidth_hz: f64, bitrate_bps: Option<f64>) -> f64 {
    match bitrate_bps {
        Some(r) if r > 0.0 && r.is_finite() && bandwidth_hz > 0.0 && bandwidth_hz.is_finite() => {
            10.0 * (bandwidth_hz / r).log10()
        }
        _ => 0.0,
    }
}

/// The probability that a packet of `bits` bits at `sinr_db` is lost.
///
/// [`ErrorModel::Threshold`]: 0 if `sinr_db` ≥ the threshold, else 1 (ns-3
/// `UanPhyPerGenDefault`). [`ErrorModel::Modulated`]: PER = 1 − (1 − BER)^bits, computed as
/// −expm1(bits · ln_1p(−BER)) so that a tiny BER over many bits is not rounded away, with
/// BER from [`ber`] at Eb/N0 = SINR + 10 log10(B / R) (the spreading gain); with no bit rate
/// (unlimited) Eb/N0 = SINR. Always in [0, 1], for any inputs.
pub fn per(
    model: &ErrorModel,
    sinr_db: f64,
    bandwidth_hz: f64,
    bitrate_bps: Option<f64>,
    bits: u64,
) -> f64 {
    match *model {
        ErrorModel::Threshold { sinr_db: threshold } => {
            if sinr_db >= threshold {
                0.0
            } else {
                1.0
            }
        }
        ErrorModel::Modulated { modulation } => {
            let ebn0_db = sinr_db + spreading_gain_db(bandwidth_hz, bitrate_bps);
            let b = ber(modulation, 10f64.powf(ebn0_db / 10.0));
            let p = -(bits as f64 * (-b).ln_1p()).exp_m1();
            if p.is_nan() {
                1.0
            } else {
                p.clamp(0.0, 1.0)
            }
        }
    }
}

/// One message's budget at `range_m`: TL, RL = SL − TL, the noise in the band, the mean SNR,
/// Eb/N0 and the PER of `bits` bits ([`per`] at the SNR: no fading, no interference).
pub fn budget(
    phy: &PhyConfig,
    water: &WaterConfig,
    range_m: f64,
    bitrate_bps: Option<f64>,
    bits: u64,
) -> Budget {
    let tl_db = transmission_loss_db(range_m, phy.carrier_khz, water.spreading_k);
    let rl_db = phy.source_level_db - tl_db;
    let noise_db = noise_in_band_db(phy.carrier_khz, phy.bandwidth_khz, water);
    let snr_db = rl_db - noise_db;
    let bandwidth_hz = phy.bandwidth_hz();
    Budget {
        range_m,
        tl_db,
        rl_db,
        noise_db,
        snr_db,
        ebn0_db: snr_db + spreading_gain_db(bandwidth_hz, bitrate_bps),
        per: per(&phy.error, snr_db, bandwidth_hz, bitrate_bps, bits),
    }
}

/// A Rayleigh fading power gain in dB from a uniform draw u ∈ [0, 1): 10 log10(−ln(1 − u)),
/// the inverse CDF of Exp(1). u is clamped into [2⁻⁵³, 1 − 2⁻⁵³] (the resolution of a
/// 53-bit draw), so the gain is finite, between −159.5 dB and +15.6 dB; NaN counts as the
/// median ½ (10 log10(ln 2) ≈ −1.59 dB).
pub fn rayleigh_gain_db(u: f64) -> f64 {
    let u = if u.is_nan() {
        0.5
    } else {
        u.clamp(MIN_DRAW, 1.0 - MIN_DRAW)
    };
    10.0 * (-(-u).ln_1p()).log10()
}

// Serde forms of the enums. An internally tagged unit variant would silently accept extra
// keys (`{ kind = "bpsk", sinr_db = 8 }`); an empty struct variant with
// `deny_unknown_fields` rejects them (as in `config.rs`).

fn default_threshold() -> f64 {
    DEFAULT_THRESHOLD_DB
}

#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// How the SINR decides whether a packet is lost.
enum ErrorModelRepr {
    /// Received if SINR ≥ `sinr_db`, lost otherwise (ns-3 `UanPhyPerGenDefault`).
    Threshold {
        /// The threshold, dB.
        #[serde(default = "default_threshold")]
        #[schemars(extend("x-range" = THRESHOLD_RANGE))]
        sinr_db: f64,
    },
    /// Coherent BPSK: BER = ½ erfc(√(Eb/N0)), PER = 1 − (1 − BER)^bits.
    Bpsk {},
    /// QPSK: BER = ½ erfc(√(Eb/N0 / 2)), PER = 1 − (1 − BER)^bits.
    Qpsk {},
    /// Non-coherent binary FSK: BER = ½ exp(−Eb/N0 / 2), PER = 1 − (1 − BER)^bits.
    Fsk {},
}

impl From<ErrorModelRepr> for ErrorModel {
    fn from(r: ErrorModelRepr) -> Self {
        let modulated = |modulation| ErrorModel::Modulated { modulation };
        match r {
            ErrorModelRepr::Threshold { sinr_db } => ErrorModel::Threshold { sinr_db },
            ErrorModelRepr::Bpsk {} => modulated(Modulation::Bpsk),
            ErrorModelRepr::Qpsk {} => modulated(Modulation::Qpsk),
            ErrorModelRepr::Fsk {} => modulated(Modulation::Fsk),
        }
    }
}

impl From<ErrorModel> for ErrorModelRepr {
    fn from(e: ErrorModel) -> Self {
        match e {
            ErrorModel::Threshold { sinr_db } => ErrorModelRepr::Threshold { sinr_db },
            ErrorModel::Modulated { modulation } => match modulation {
                Modulation::Bpsk => ErrorModelRepr::Bpsk {},
                Modulation::Qpsk => ErrorModelRepr::Qpsk {},
                Modulation::Fsk => ErrorModelRepr::Fsk {},
            },
        }
    }
}

#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// Per-packet fading on top of the mean SNR.
enum FadingRepr {
    /// The SNR is the mean SNR.
    None {},
    /// The SNR is the mean SNR times an Exp(1) power gain drawn per packet.
    Rayleigh {},
}

impl From<FadingRepr> for Fading {
    fn from(r: FadingRepr) -> Self {
        match r {
            FadingRepr::None {} => Fading::None,
            FadingRepr::Rayleigh {} => Fading::Rayleigh,
        }
    }
}

impl From<Fading> for FadingRepr {
    fn from(f: Fading) -> Self {
        match f {
            Fading::None => FadingRepr::None {},
            Fading::Rayleigh => FadingRepr::Rayleigh {},
        }
    }
}

#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
/// How the noise density is taken over the modem's band.
enum NoiseBandRepr {
    /// The density integrated over [fc − B/2, fc + B/2] in linear power.
    Integrated {},
    /// ns-3's approximation: psd(fc) + 10 log10(B_Hz).
    Carrier {},
}

impl From<NoiseBandRepr> for NoiseBand {
    fn from(r: NoiseBandRepr) -> Self {
        match r {
            NoiseBandRepr::Integrated {} => NoiseBand::Integrated,
            NoiseBandRepr::Carrier {} => NoiseBand::Carrier,
        }
    }
}

impl From<NoiseBand> for NoiseBandRepr {
    fn from(n: NoiseBand) -> Self {
        match n {
            NoiseBand::Integrated => NoiseBandRepr::Integrated {},
            NoiseBand::Carrier => NoiseBandRepr::Carrier {},
        }
    }
}
