//! `murmur budget`: the link budget of each modem preset against range, from murmur's own
//! physical layer ([`murmur_common::channel::phy`]).
//!
//! For every preset with a published modem ([`Preset::phy`]) and every range, one row:
//! [`phy::budget`] at that range in the water given by the flags (wind, shipping, the noise
//! band; practical spreading k = 1.5), at the preset's bit rate, for one packet, plus the
//! one-way delay range / sound speed. No fading, no interference: the mean SNR's PER, as in
//! `shared/channel-facts.md`, "Link budgets from these formulas".
//!
//! **The packet.** Its bits are 8 × max(`min_frame_bytes`, payload) where the payload is
//! `--payload-bytes` (default: the preset's minimum frame, or 256 bytes for a preset that
//! pads to none), capped at the preset's `max_payload_bytes` (a longer message is split
//! into packets, and the PER is one packet's).
//!
//! Outputs: a table on stdout, `DIR/budget.csv` ([`BUDGET_HEADER`], one row per preset ×
//! range, ranges ascending) and, unless `--no-plot`, `DIR/link_budget.png`
//! ([`crate::plot::budget`]).

use crate::experiments::table::render;
use anyhow::{bail, Context, Result};
use murmur_common::channel::phy::{self, Budget, NoiseBand, WaterConfig};
use murmur_common::channel::{
    Preset, DEFAULT_SOUND_SPEED_M_S, MAX_FRAME_BYTES, MAX_RANGE_M, SOUND_SPEED_RANGE_M_S,
};
use murmur_common::config::Range;
use std::path::{Path, PathBuf};

/// The default `--range-km`.
pub const DEFAULT_RANGES_KM: &str = "0.5,1,2,3,4,5,6,8,10";

/// The payload of a preset that pads to no minimum frame, bytes.
pub const DEFAULT_PAYLOAD_BYTES: usize = 256;

/// The ranges `--range-km` accepts, km: `[0, 100]` (a link's `range_m` limit).
pub const RANGE_KM_RANGE: Range = Range::closed(0.0, MAX_RANGE_M / 1000.0);

/// The sound speeds `--sound-speed` accepts, m/s (a link's limits).
pub const SOUND_SPEED_RANGE: Range =
    Range::closed(SOUND_SPEED_RANGE_M_S.0, SOUND_SPEED_RANGE_M_S.1);

/// The columns of `budget.csv`, in order.
pub const BUDGET_HEADER: [&str; 10] = [
    "preset",
    "range_km",
    "tl_db",
    "rl_db",
    "noise_db",
    "snr_db",
    "ebn0_db",
    "per",
    "delay_s",
    "packet_bytes",
];

/// `--noise-band`: how the noise density is taken over the modem's band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum NoiseBandArg {
    /// The density integrated over the band (murmur's default).
    Integrated,
    /// ns-3's density at the carrier times the bandwidth.
    Carrier,
}

impl From<NoiseBandArg> for NoiseBand {
    fn from(n: NoiseBandArg) -> Self {
        match n {
            NoiseBandArg::Integrated => NoiseBand::Integrated,
            NoiseBandArg::Carrier => NoiseBand::Carrier,
        }
    }
}

/// Arguments of `murmur budget`.
#[derive(Debug, Clone, clap::Args)]
pub struct BudgetArgs {
    /// A modem preset with a physical layer (repeatable): whoi-fsk80, whoi-psk5000,
    /// nanomodem, sonardyne-9000, evologics-s2cr [default: all of them].
    #[arg(long = "preset", value_name = "NAME")]
    pub presets: Vec<String>,
    /// Ranges, km, comma-separated, each in [0, 100] (sorted, repeats dropped).
    #[arg(long, value_name = "LIST", default_value = DEFAULT_RANGES_KM,
          allow_hyphen_values = true)]
    pub range_km: String,
    /// Wind speed at the surface, m/s, in [0, 50].
    #[arg(long, value_name = "M_S", default_value_t = phy::DEFAULT_WIND_M_S,
          allow_hyphen_values = true)]
    pub wind: f64,
    /// Shipping activity, in [0, 1].
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub shipping: f64,
    /// Payload of one packet, bytes [default: the preset's minimum frame, or 256 if it
    /// pads to none]; padded to the minimum frame and capped at the preset's largest
    /// payload.
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u64).range(1..=MAX_FRAME_BYTES as u64))]
    pub payload_bytes: Option<u64>,
    /// How the noise density is taken over the band.
    #[arg(long, value_enum, default_value_t = NoiseBandArg::Integrated)]
    pub noise_band: NoiseBandArg,
    /// Speed of sound, m/s, in [1400, 1600] (for the one-way delay).
    #[arg(long, value_name = "M_S", default_value_t = DEFAULT_SOUND_SPEED_M_S,
          allow_hyphen_values = true)]
    pub sound_speed: f64,
    /// Output folder for budget.csv and link_budget.png.
    #[arg(short, long, default_value = "out/budget")]
    pub out: PathBuf,
    /// Do not draw link_budget.png.
    #[arg(long)]
    pub no_plot: bool,
}

/// One preset at one range.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetRow {
    /// The preset's name.
    pub preset: String,
    /// The range, km.
    pub range_km: f64,
    /// The budget at that range ([`phy::budget`]).
    pub budget: Budget,
    /// One-way delay, range / sound speed, s.
    pub delay_s: f64,
    /// Bytes of the packet whose PER this is.
    pub packet_bytes: usize,
}

/// The validated inputs of a budget: presets, ranges, water and sound speed.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetPlan {
    /// The presets, in the order given (each has a physical layer).
    pub presets: Vec<Preset>,
    /// Ranges, km, ascending, without repeats.
    pub ranges_km: Vec<f64>,
    /// The water.
    pub water: WaterConfig,
    /// `--payload-bytes`, if given.
    pub payload_bytes: Option<usize>,
    /// Speed of sound, m/s.
    pub sound_speed_m_s: f64,
}

/// `Ok` if `v` is in `range`, else `FLAG must be in [lo, hi] UNIT, got V`.
fn check(flag: &str, v: f64, range: &Range, unit: &str) -> Result<()> {
    if range.contains(v) {
        Ok(())
    } else {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        bail!("{flag} must be {}{unit}, got {v}", range.phrase())
    }
}

/// The presets that have a physical layer, by name.
fn phy_preset_names() -> Vec<&'static str> {
    Preset::ALL
        .into_iter()
        .filter(|p| p.phy().is_some())
        .map(Preset::name)
        .collect()
}

/// Parse `--range-km`: comma-separated kilometres, each in [`RANGE_KM_RANGE`].
pub fn parse_ranges_km(list: &str) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for item in list.split(',') {
        let item = item.trim();
        let v: f64 = item.parse().with_context(|| {
            format!(
                "--range-km: {item:?} is not a number (a comma-separated list of km, each {})",
                RANGE_KM_RANGE.phrase()
            )
        })?;
        check("--range-km", v, &RANGE_KM_RANGE, "km")?;
        out.push(v);
    }
    out.sort_by(f64::total_cmp);
    out.dedup();
    Ok(out)
}

impl BudgetPlan {
    /// Check every flag of `a`; errors name the flag and what it accepts.
    pub fn from_args(a: &BudgetArgs) -> Result<Self> {
        let known = phy_preset_names();
        let presets = if a.presets.is_empty() {
            Preset::ALL
                .into_iter()
                .filter(|p| p.phy().is_some())
                .collect()
        } else {
            let mut v = Vec::new();
            for name in &a.presets {
                let p = Preset::from_name(name).with_context(|| {
                    format!(
                        "--preset {name} is not one of the presets with a physical layer: {}",
                        known.join(", ")
                    )
                })?;
                if p.phy().is_none() {
                    bail!(
                        "--preset {name}: this preset has no physical layer (no modem); \
                         presets with one: {}",
                        known.join(", ")
                    );
                }
                if !v.contains(&p) {
                    v.push(p);
                }
            }
            v
        };
        let ranges_km = parse_ranges_km(&a.range_km)?;
        check("--wind", a.wind, &phy::WIND_RANGE, "m/s")?;
        check("--shipping", a.shipping, &phy::SHIPPING_RANGE, "")?;
        check("--sound-speed", a.sound_speed, &SOUND_SPEED_RANGE, "m/s")?;
        let payload_bytes = a
            .payload_bytes
            .map(|n| usize::try_from(n).context("--payload-bytes does not fit this machine"))
            .transpose()?;
        Ok(BudgetPlan {
            presets,
            ranges_km,
            water: WaterConfig {
                wind_m_s: a.wind,
                shipping: a.shipping,
                noise_band: a.noise_band.into(),
                ..WaterConfig::default()
            },
            payload_bytes,
            sound_speed_m_s: a.sound_speed,
        })
    }

    /// Bytes of one packet of `preset`: max(min frame, payload), the payload capped at
    /// the preset's largest (see the module docs).
    pub fn packet_bytes(&self, preset: Preset) -> usize {
        let c = preset.config();
        let payload = self.payload_bytes.unwrap_or(if c.min_frame_bytes > 0 {
            c.min_frame_bytes
        } else {
            DEFAULT_PAYLOAD_BYTES
        });
        let payload = c.max_payload_bytes.map_or(payload, |m| payload.min(m));
        payload.max(c.min_frame_bytes)
    }

    /// One row per preset × range, presets in order, ranges ascending.
    pub fn rows(&self) -> Vec<BudgetRow> {
        let mut rows = Vec::new();
        for &p in &self.presets {
            let Some(modem) = p.phy() else { continue };
            let bytes = self.packet_bytes(p);
            let bits = 8 * bytes as u64;
            let bitrate = p.config().bitrate_bps;
            for &km in &self.ranges_km {
                let range_m = km * 1000.0;
                rows.push(BudgetRow {
                    preset: p.name().to_string(),
                    range_km: km,
                    budget: phy::budget(&modem, &self.water, range_m, bitrate, bits),
                    delay_s: range_m / self.sound_speed_m_s,
                    packet_bytes: bytes,
                });
            }
        }
        rows
    }
}

/// A short name of an error model: `BPSK`, `threshold 8 dB`.
fn error_model(e: &phy::ErrorModel) -> String {
    match e {
        phy::ErrorModel::Threshold { sinr_db } => format!("threshold {sinr_db} dB"),
        phy::ErrorModel::Modulated { modulation } => match modulation {
            phy::Modulation::Bpsk => "BPSK".into(),
            phy::Modulation::Qpsk => "QPSK".into(),
            phy::Modulation::Fsk => "non-coherent FSK".into(),
        },
    }
}

/// The cells of one row, as printed and as written (`BUDGET_HEADER` order).
fn cells(r: &BudgetRow, csv: bool) -> Vec<String> {
    let b = &r.budget;
    let f = |v: f64, d: usize| {
        if csv {
            format!("{v}")
        } else {
            format!("{v:.d$}")
        }
    };
    vec![
        r.preset.clone(),
        if csv {
            format!("{}", r.range_km)
        } else {
            format!("{:.1}", r.range_km)
        },
        f(b.tl_db, 1),
        f(b.rl_db, 1),
        f(b.noise_db, 1),
        f(b.snr_db, 1),
        f(b.ebn0_db, 1),
        if csv {
            format!("{:e}", b.per)
        } else if b.per == 0.0 {
            "0".into()
        } else {
            format!("{:.2e}", b.per)
        },
        f(r.delay_s, 3),
        r.packet_bytes.to_string(),
    ]
}

/// The printed table of `rows`.
pub fn table(rows: &[BudgetRow]) -> String {
    let headers = [
        "preset", "range km", "TL dB", "RL dB", "noise dB", "SNR dB", "Eb/N0 dB", "PER", "delay s",
        "packet B",
    ];
    let body: Vec<Vec<String>> = rows.iter().map(|r| cells(r, false)).collect();
    render(&headers, &body, 1)
}

/// Write `rows` to `path` as CSV ([`BUDGET_HEADER`]; full precision).
pub fn write_csv(path: &Path, rows: &[BudgetRow]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record(BUDGET_HEADER)
        .with_context(|| format!("writing {}", path.display()))?;
    for r in rows {
        w.write_record(cells(r, true))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// `murmur budget`: print the table, write `budget.csv` and (unless `--no-plot`) the
/// figure.
pub fn cmd_budget(a: &BudgetArgs) -> Result<()> {
    let plan = BudgetPlan::from_args(a)?;
    let rows = plan.rows();
    let w = &plan.water;
    println!(
        "link budget: wind {} m/s, shipping {}, k = {}, {} noise, sound speed {} m/s; \
         mean SNR, no fading",
        w.wind_m_s,
        w.shipping,
        w.spreading_k,
        match w.noise_band {
            NoiseBand::Integrated => "integrated",
            NoiseBand::Carrier => "carrier (ns-3)",
        },
        plan.sound_speed_m_s
    );
    for &p in &plan.presets {
        if let Some(m) = p.phy() {
            let c = p.config();
            println!(
                "  {}: {} dB re 1 µPa at 1 m, {} kHz carrier, {} kHz band, {}, {} bps, \
                 {}-byte packet",
                p.name(),
                m.source_level_db,
                m.carrier_khz,
                m.bandwidth_khz,
                error_model(&m.error),
                c.bitrate_bps
                    .map_or("unlimited".to_string(), |r| r.to_string()),
                plan.packet_bytes(p)
            );
        }
    }
    print!("{}", table(&rows));
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let csv_path = a.out.join("budget.csv");
    write_csv(&csv_path, &rows)?;
    println!("wrote {}", csv_path.display());
    if !a.no_plot {
        let st = crate::plot::style::Style::new(None)?;
        let png =
            crate::plot::budget::plot_budget(&a.out, &rows, &plan.water, plan.sound_speed_m_s, &st)
                .with_context(|| {
                    format!(
                        "drawing {}/link_budget.png (budget.csv is written; --no-plot skips this)",
                        a.out.display()
                    )
                })?;
        println!("wrote {}", png.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_sorted_checked_and_deduplicated() {
        assert_eq!(
            parse_ranges_km("3, 1,1,0.5").ok(),
            Some(vec![0.5, 1.0, 3.0])
        );
        assert!(parse_ranges_km("-1").is_err());
        assert!(parse_ranges_km("101").is_err());
        assert!(parse_ranges_km("1,,2").is_err());
        assert!(parse_ranges_km("nan").is_err());
    }

    #[test]
    fn packets_pad_to_the_frame_and_cap_at_the_payload() {
        let mut plan = BudgetPlan {
            presets: vec![],
            ranges_km: vec![1.0],
            water: WaterConfig::default(),
            payload_bytes: None,
            sound_speed_m_s: 1500.0,
        };
        assert_eq!(plan.packet_bytes(Preset::WhoiPsk5000), 256);
        assert_eq!(plan.packet_bytes(Preset::WhoiFsk80), 32);
        assert_eq!(plan.packet_bytes(Preset::Nanomodem), 64);
        assert_eq!(plan.packet_bytes(Preset::Sonardyne9000), 256);
        plan.payload_bytes = Some(41);
        assert_eq!(plan.packet_bytes(Preset::WhoiPsk5000), 256);
        assert_eq!(plan.packet_bytes(Preset::Sonardyne9000), 41);
        plan.payload_bytes = Some(5000);
        assert_eq!(plan.packet_bytes(Preset::WhoiPsk5000), 2048);
    }
}
