//! The physical layer against values computed without murmur, its invariants, its config.
//!
//! Every literal in the tables below was computed independently of this crate (Python's
//! `math.log10`, `math.erfc`, `math.log1p`/`math.expm1`, and a 100 000-interval Simpson
//! integral for the band noise), or is quoted from `shared/channel-facts.md`; the comment
//! beside each says which.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::phy::*;
use super::ChannelError;
use proptest::prelude::*;

/// Tolerance for a value computed independently to full precision, dB.
const COMPUTED_DB: f64 = 0.05;
/// Tolerance for a figure the facts round to whole dB.
const FACTS_DB: f64 = 0.5;

fn close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} ± {tol}"
    );
}

fn rel_close(got: f64, want: f64, rel: f64, what: &str) {
    assert!(
        (got - want).abs() <= rel * want.abs(),
        "{what}: got {got:e}, want {want:e} (relative {rel})"
    );
}

fn water(wind_m_s: f64, noise_band: NoiseBand) -> WaterConfig {
    WaterConfig {
        wind_m_s,
        noise_band,
        ..WaterConfig::default()
    }
}

/// The facts' first modem class: 185 dB, 25 kHz, 5 kHz band, BPSK (5000 bps, 256 bytes).
fn whoi() -> PhyConfig {
    PhyConfig::default()
}

/// The facts' Nanomodem class: 168 dB, 28 kHz, 8 kHz band, BPSK (640 bps, 64 bytes).
fn nanomodem() -> PhyConfig {
    PhyConfig {
        source_level_db: 168.0,
        carrier_khz: 28.0,
        bandwidth_khz: 8.0,
        ..PhyConfig::default()
    }
}

#[test]
fn thorp_matches_the_formula_and_the_facts() {
    // (f kHz, α from the formula in Python, the facts' rounded figure if any)
    let table: [(f64, f64, Option<f64>); 6] = [
        (0.3, 0.012_072_568_807_339_448, None), // low-frequency branch (ns-3)
        (10.0, 1.187_029_938_708_156_7, Some(1.19)), // facts: 1.19 at 10 kHz
        (20.0, 4.133_836_796_896_648, Some(4.13)), // facts: 4.13 at 20 kHz
        (25.0, 6.104_805_101_255_98, Some(6.10)), // facts: 6.10 at 25 kHz
        (30.0, 8.280_377_913_429_524, Some(8.28)), // facts: 8.28 at 30 kHz
        (100.0, 34.068_662_759_965_136, None),  // formula
    ];
    for (f, want, facts) in table {
        close(thorp_db_per_km(f), want, 1e-9, &format!("α({f} kHz)"));
        if let Some(x) = facts {
            // The facts give two decimals.
            close(
                thorp_db_per_km(f),
                x,
                0.005,
                &format!("α({f} kHz) vs facts"),
            );
        }
    }
}

#[test]
fn transmission_loss_matches_the_formula_and_the_worked_example() {
    // (d m, TL at 25 kHz with k = 1.5 from the formula in Python, the facts' figure if any)
    let table: [(f64, f64, Option<f64>); 7] = [
        (0.5, 0.006_104_805_101_255_981, None), // below 1 m counts as 1 m
        (1.0, 0.006_104_805_101_255_981, None),
        (500.0, 43.536_952_615_668_27, None),
        (1000.0, 51.104_805_101_255_98, Some(51.0)), // facts: "TL ≈ 51 dB at 1 km"
        (3000.0, 70.471_234_124_562_88, None),
        (5000.0, 86.008_575_571_320_18, Some(86.0)), // facts: "86 dB at 5 km"
        (8000.0, 107.384_790_614_927, None),
    ];
    for (d, want, facts) in table {
        let tl = transmission_loss_db(d, 25.0, 1.5);
        close(tl, want, COMPUTED_DB, &format!("TL({d} m)"));
        if let Some(x) = facts {
            close(tl, x, FACTS_DB, &format!("TL({d} m) vs facts"));
        }
    }
    // Facts' worked example: SL 185 dB gives a received level of about 134 dB at 1 km.
    close(
        185.0 - transmission_loss_db(1000.0, 25.0, 1.5),
        134.0,
        FACTS_DB,
        "RL at 1 km",
    );
}

#[test]
fn noise_psd_matches_the_four_part_formula() {
    // (f kHz, wind m/s, shipping, PSD from the facts' four parts summed in Python)
    let table = [
        (25.0, 1.0, 0.0, 29.366_037_088_073_455),
        (25.0, 10.0, 0.0, 45.484_964_735_785_42),
        (1.0, 1.0, 0.5, 51.897_907_455_356_99),
        (10.0, 5.0, 1.0, 46.093_696_115_315_346),
        (0.1, 1.0, 0.0, 58.198_704_871_658_11),
    ];
    for (f, w, s, want) in table {
        close(
            noise_psd_db(f, w, s),
            want,
            COMPUTED_DB,
            &format!("psd({f} kHz, {w} m/s, s {s})"),
        );
    }
}

#[test]
fn noise_in_band_matches_a_fine_integral_and_the_carrier_approximation() {
    // (fc kHz, B kHz, wind, shipping, 100 000-interval Simpson in Python,
    //  psd(fc) + 10 log10(B_Hz) in Python)
    let table = [
        (
            25.0,
            5.0,
            1.0,
            0.0,
            66.396_056_665_321_54,
            66.355_737_131_433_64,
        ),
        (
            25.0,
            5.0,
            10.0,
            0.0,
            82.515_571_612_891_88,
            82.474_664_779_145_6,
        ),
        (
            28.0,
            8.0,
            1.0,
            0.0,
            67.580_037_483_378_59,
            67.497_453_519_444_24,
        ),
        (
            10.0,
            8.0,
            1.0,
            0.5,
            76.492_091_450_146_2,
            75.855_996_608_400_09,
        ),
        (
            2.0,
            2.0,
            1.0,
            0.0,
            81.804_155_173_990_9,
            81.328_405_248_559_59,
        ),
    ];
    for (fc, b, w, s, integrated, carrier) in table {
        let wc = WaterConfig {
            wind_m_s: w,
            shipping: s,
            ..WaterConfig::default()
        };
        let what = format!("noise in {b} kHz at {fc} kHz, {w} m/s, s {s}");
        // The brief's bound for the integration: within 0.01 dB of a much finer integral.
        close(noise_in_band_db(fc, b, &wc), integrated, 0.01, &what);
        let wc = WaterConfig {
            noise_band: NoiseBand::Carrier,
            ..wc
        };
        close(noise_in_band_db(fc, b, &wc), carrier, 1e-9, &what);
    }
}

#[test]
fn integrated_noise_is_within_1_db_of_the_carrier_approximation_at_25_khz() {
    // Measured: integrated − carrier = +0.040 dB at 1 m/s and +0.041 dB at 10 m/s for a
    // 5 kHz band at 25 kHz (the PSD is convex in f, so the band average exceeds psd(fc)).
    for w in [1.0, 10.0] {
        let d = noise_in_band_db(25.0, 5.0, &water(w, NoiseBand::Integrated))
            - noise_in_band_db(25.0, 5.0, &water(w, NoiseBand::Carrier));
        assert!(d.abs() < 1.0, "{w} m/s: {d} dB");
        close(d, 0.040, 0.002, &format!("difference at {w} m/s"));
    }
}

#[test]
fn ber_matches_textbook_values() {
    // (modulation, Eb/N0 linear, BER from Python's math.erfc / math.exp)
    let table = [
        (Modulation::Bpsk, 0.0, 0.5),
        (Modulation::Bpsk, 1.0, 0.078_649_603_525_142_57),
        (Modulation::Bpsk, 4.0, 0.002_338_867_490_523_632_7),
        (Modulation::Bpsk, 10.0, 3.872_108_215_522_037e-6),
        (Modulation::Qpsk, 1.0, 0.158_655_253_931_457_02),
        (Modulation::Qpsk, 10.0, 0.000_782_701_129_001_274_4),
        (Modulation::Fsk, 1.0, 0.303_265_329_856_316_7),
        (Modulation::Fsk, 10.0, 0.003_368_973_499_542_733_5),
    ];
    for (m, x, want) in table {
        rel_close(ber(m, x), want, 1e-9, &format!("{m:?} at {x}"));
    }
    // Textbook: BPSK needs Eb/N0 = 9.59 dB for a BER of 1e−5 (Python: 9.953e−6).
    rel_close(
        ber(Modulation::Bpsk, 10f64.powf(0.959)),
        9.953_002_176_773_31e-6,
        1e-6,
        "BPSK at 9.59 dB",
    );
    close(
        ber(Modulation::Bpsk, 10f64.powf(0.959)),
        1e-5,
        1e-6,
        "≈ 1e-5",
    );
}

/// One row of the facts' link-budget table at one range: the facts' rounded SNR and the
/// SNR and PER computed in Python with the carrier and with the integrated noise.
struct Row {
    range_m: f64,
    facts_snr_db: f64,
    carrier: (f64, f64),
    integrated: (f64, f64),
}

fn row(range_m: f64, facts_snr_db: f64, carrier: (f64, f64), integrated: (f64, f64)) -> Row {
    Row {
        range_m,
        facts_snr_db,
        carrier,
        integrated,
    }
}

/// The cells whose SNR is not within [`FACTS_DB`] of the facts' rounded figure, as
/// `(noise band, range m)`.
type Misses = Vec<(NoiseBand, f64)>;

/// Checks a modem class against its rows: the budget against the Python values to
/// [`COMPUTED_DB`] (PER to 1e−4 relative), every cell within [`FACTS_BAND_DB`] of the facts,
/// and returns the cells that miss the facts' rounding.
fn check_rows(phy: &PhyConfig, wind: f64, bitrate: f64, bits: u64, rows: &[Row]) -> Misses {
    let mut misses = Vec::new();
    for r in rows {
        for (band, (snr, per)) in [
            (NoiseBand::Carrier, r.carrier),
            (NoiseBand::Integrated, r.integrated),
        ] {
            let b = budget(phy, &water(wind, band), r.range_m, Some(bitrate), bits);
            let what = format!(
                "{} dB, {wind} m/s, {} m, {band:?}",
                phy.source_level_db, r.range_m
            );
            close(b.snr_db, snr, COMPUTED_DB, &what);
            close(b.rl_db, phy.source_level_db - b.tl_db, 1e-12, &what);
            close(b.snr_db, b.rl_db - b.noise_db, 1e-12, &what);
            if per == 0.0 {
                assert!(b.per < 1e-300, "{what}: PER {}", b.per);
            } else {
                rel_close(b.per, per, 1e-4, &what);
            }
            close(b.snr_db, r.facts_snr_db, FACTS_BAND_DB, &what);
            if (b.snr_db - r.facts_snr_db).abs() > FACTS_DB {
                misses.push((band, r.range_m));
            }
        }
    }
    misses
}

/// The facts' rounding plus the 0.04–0.08 dB between the two noise bands: every cell of
/// the facts' table is within this of both.
const FACTS_BAND_DB: f64 = FACTS_DB + 0.1;

#[test]
fn the_facts_link_budget_table_is_reproduced_best_by_the_carrier_approximation() {
    // Facts' table, "185 dB, 25 kHz, 5 kHz band, 5000 bps, 256-byte frame" (2048 bits);
    // SNR and PER of the carrier and integrated noise from Python.
    let calm = [
        row(1000.0, 67.0, (67.5395, 0.0), (67.4991, 0.0)),
        row(3000.0, 48.0, (48.1730, 0.0), (48.1327, 0.0)),
        row(5000.0, 33.0, (32.6357, 0.0), (32.5954, 0.0)),
        row(
            8000.0,
            11.0,
            (11.2595, 2.397_130e-4),
            (11.2192, 2.723_997e-4),
        ),
    ];
    let windy = [
        row(1000.0, 51.0, (51.4205, 0.0), (51.3796, 0.0)),
        row(3000.0, 32.0, (32.0541, 0.0), (32.0132, 0.0)),
        row(
            5000.0,
            17.0,
            (16.5168, 2.863_805e-18),
            (16.4759, 4.380_410e-18),
        ),
        row(8000.0, -5.0, (-4.8595, 1.0), (-4.9004, 1.0)),
    ];
    // Two cells sit on a rounding edge, 0.04 dB apart between the bands: the carrier's
    // 67.54 dB at 1 km is printed 67, the integrated 16.48 dB at 5 km in 10 m/s is printed
    // 17. Every other SNR cell rounds to the facts' figure with either band.
    assert_eq!(
        check_rows(&whoi(), 1.0, 5000.0, 2048, &calm),
        vec![(NoiseBand::Carrier, 1000.0)]
    );
    assert_eq!(
        check_rows(&whoi(), 10.0, 5000.0, 2048, &windy),
        vec![(NoiseBand::Integrated, 5000.0)]
    );
    // The PER decides: facts "11 dB, PER 2e−4" at 8 km. The carrier's 2.40e−4 rounds to
    // it, the integrated 2.72e−4 (3e−4) does not.
    let at8 = |band| budget(&whoi(), &water(1.0, band), 8000.0, Some(5000.0), 2048).per;
    assert!((1.5e-4..2.5e-4).contains(&at8(NoiseBand::Carrier)));
    assert!(!(1.5e-4..2.5e-4).contains(&at8(NoiseBand::Integrated)));
    // Facts: "−5 dB, PER 1" at 8 km in a 10 m/s wind.
    let b = budget(
        &whoi(),
        &water(10.0, NoiseBand::Carrier),
        8000.0,
        Some(5000.0),
        2048,
    );
    assert_eq!(b.per, 1.0);
    // The spreading gain is 10 log10(5000 / 5000) = 0 dB here.
    close(b.ebn0_db, b.snr_db, 1e-12, "Eb/N0 at B = R");
}

#[test]
fn the_facts_nanomodem_rows_are_reproduced() {
    // Facts' table, "168 dB … 28 kHz, 8 kHz band", BPSK, 640 bps, 64-byte messages (512
    // bits); SNR and PER of the carrier and integrated noise from Python.
    let calm = [
        row(1000.0, 48.0, (48.1110, 0.0), (48.0284, 0.0)),
        row(3000.0, 26.0, (26.1712, 0.0), (26.0886, 0.0)),
        row(
            5000.0,
            8.0,
            (8.0604, 2.973_723e-34),
            (7.9778, 1.353_927e-33),
        ),
        row(8000.0, -17.0, (-17.1760, 1.0), (-17.2586, 1.0)),
    ];
    let windy = [
        row(1000.0, 32.0, (32.0463, 0.0), (31.9618, 0.0)),
        row(
            3000.0,
            10.0,
            (10.1064, 2.957_289e-55),
            (10.0219, 3.520_729e-54),
        ),
        row(5000.0, -8.0, (-8.0044, 0.999_994_3), (-8.0888, 0.999_996_8)),
    ];
    // Every cell rounds to the facts' figure with either band.
    assert_eq!(check_rows(&nanomodem(), 1.0, 640.0, 512, &calm), vec![]);
    assert_eq!(check_rows(&nanomodem(), 10.0, 640.0, 512, &windy), vec![]);
    // Spreading gain 10 log10(8000 / 640) = 10.969 dB (Python).
    let b = budget(
        &nanomodem(),
        &WaterConfig::default(),
        3000.0,
        Some(640.0),
        512,
    );
    close(b.ebn0_db - b.snr_db, 10.969_100_130_080_564, 1e-9, "gain");
}

#[test]
fn per_keeps_a_tiny_ber_over_many_bits() {
    // BPSK at 20 dB (Eb/N0 = 100, no bit rate): BER = ½ erfc(10) = 1.0442e−45 (Python);
    // 1 − (1 − BER)^1000 computed naively is 0, the stable form is 1000 · BER.
    let p = per(&ErrorModel::default(), 20.0, 5000.0, None, 1000);
    rel_close(p, 1.044_243_791_881_272_4e-42, 1e-9, "PER");
    assert_eq!(1.0 - (1.0 - 1.044e-45f64).powi(1000), 0.0);
}

#[test]
fn transmission_loss_grows_with_range_and_frequency() {
    let ranges = [1.0, 10.0, 100.0, 1000.0, 3000.0, 10_000.0, 100_000.0];
    for f in [1.0, 10.0, 25.0, 100.0] {
        for w in ranges.windows(2) {
            assert!(transmission_loss_db(w[1], f, 1.5) > transmission_loss_db(w[0], f, 1.5));
        }
    }
    for d in [10.0, 1000.0, 5000.0] {
        let mut last = f64::NEG_INFINITY;
        for i in 0..=99 {
            let f = 1.0 + i as f64;
            let tl = transmission_loss_db(d, f, 1.5);
            assert!(tl > last, "TL({d} m) not increasing at {f} kHz");
            last = tl;
        }
    }
}

#[test]
fn per_is_a_probability_falling_with_sinr_and_rising_with_bits() {
    let models = [
        ErrorModel::Modulated {
            modulation: Modulation::Bpsk,
        },
        ErrorModel::Modulated {
            modulation: Modulation::Qpsk,
        },
        ErrorModel::Modulated {
            modulation: Modulation::Fsk,
        },
        ErrorModel::Threshold { sinr_db: 8.0 },
    ];
    for m in &models {
        for rate in [None, Some(80.0), Some(5000.0)] {
            for bits in [0u64, 1, 256, 2048, 1 << 40] {
                let mut last = 1.0;
                for i in 0..=400 {
                    let sinr = -40.0 + 0.2 * i as f64;
                    let p = per(m, sinr, 5000.0, rate, bits);
                    assert!((0.0..=1.0).contains(&p), "{m:?} {sinr} dB: {p}");
                    assert!(p <= last, "{m:?}: PER rose at {sinr} dB");
                    last = p;
                    let more = per(m, sinr, 5000.0, rate, bits.saturating_mul(2).max(1));
                    assert!(more >= p, "{m:?}: PER fell with more bits at {sinr} dB");
                }
            }
        }
    }
    assert_eq!(
        per(&models[0], -40.0, 5000.0, None, 0),
        0.0,
        "no bits, no loss"
    );
}

#[test]
fn threshold_is_a_step_at_its_threshold() {
    let m = ErrorModel::Threshold { sinr_db: 8.0 };
    assert_eq!(per(&m, 8.0, 5000.0, Some(80.0), 256), 0.0);
    assert_eq!(per(&m, 8.0 - 1e-9, 5000.0, Some(80.0), 256), 1.0);
    assert_eq!(per(&m, 100.0, 5000.0, None, 1), 0.0);
    assert_eq!(per(&m, -100.0, 5000.0, None, 1), 1.0);
}

#[test]
fn rayleigh_gain_has_the_exponential_median_and_stays_finite() {
    // The median of Exp(1) is ln 2: 10 log10(ln 2) = −1.591 745 389 548 616 dB (Python).
    close(
        rayleigh_gain_db(0.5),
        -1.591_745_389_548_616,
        1e-9,
        "median",
    );
    // An empirical median over an even grid of draws.
    let n = 10_001;
    let mut g: Vec<f64> = (0..n)
        .map(|i| rayleigh_gain_db((i as f64 + 0.5) / n as f64))
        .collect();
    g.sort_by(f64::total_cmp);
    close(g[n / 2], -1.591_745_389_548_616, 1e-3, "grid median");
    // Clamped at the resolution of a 53-bit draw (Python: −159.546 and +15.651 dB).
    close(
        rayleigh_gain_db(0.0),
        -159.545_897_701_910_04,
        1e-6,
        "u = 0",
    );
    close(rayleigh_gain_db(1.0), 15.651_013_306_459_273, 1e-6, "u = 1");
    assert!(rayleigh_gain_db(f64::NAN).is_finite());
}

fn field_of(e: ChannelError) -> String {
    match e {
        ChannelError::InvalidField { field, .. } => field,
        other => panic!("not an InvalidField: {other:?}"),
    }
}

#[test]
fn defaults_validate() {
    PhyConfig::default().validate("").unwrap();
    PhyConfig::default().validate("links.uplink").unwrap();
    WaterConfig::default().validate("").unwrap();
    nanomodem().validate("").unwrap();
}

#[test]
fn out_of_range_phy_fields_are_named() {
    let bad = |f: fn(&mut PhyConfig)| {
        let mut c = PhyConfig::default();
        f(&mut c);
        field_of(c.validate("links.uplink").unwrap_err())
    };
    let sl = |c: &mut PhyConfig| c.source_level_db = -1.0;
    let low = |c: &mut PhyConfig| c.carrier_khz = 0.5;
    let high = |c: &mut PhyConfig| c.carrier_khz = 150.0;
    assert_eq!(bad(sl), "links.uplink.phy.source_level_db");
    assert_eq!(bad(low), "links.uplink.phy.carrier_khz");
    assert_eq!(bad(high), "links.uplink.phy.carrier_khz");
    let wide = PhyConfig {
        carrier_khz: 10.0,
        bandwidth_khz: 12.0,
        ..PhyConfig::default()
    };
    let e = wide.validate("").unwrap_err();
    assert!(e.to_string().contains("carrier_khz"), "{e}");
    assert_eq!(field_of(e), "phy.bandwidth_khz");
    let nan = PhyConfig {
        error: ErrorModel::Threshold { sinr_db: f64::NAN },
        ..PhyConfig::default()
    };
    assert_eq!(field_of(nan.validate("").unwrap_err()), "phy.error.sinr_db");
}

#[test]
fn out_of_range_water_fields_are_named() {
    let calm = WaterConfig {
        wind_m_s: -0.1,
        ..WaterConfig::default()
    };
    assert_eq!(field_of(calm.validate("").unwrap_err()), "water.wind_m_s");
    let busy = WaterConfig {
        shipping: 1.5,
        ..WaterConfig::default()
    };
    let e = busy.validate("").unwrap_err();
    assert_eq!(
        e.to_string(),
        "water.shipping: must be in [0, 1], got 1.5",
        "the message"
    );
    let flat = WaterConfig {
        spreading_k: 3.0,
        ..WaterConfig::default()
    };
    assert_eq!(
        field_of(flat.validate("sea").unwrap_err()),
        "sea.water.spreading_k"
    );
}

#[test]
fn toml_round_trips_and_rejects_unknown_keys() {
    let phy: PhyConfig = toml::from_str(
        "source_level_db = 168.0\ncarrier_khz = 28.0\nbandwidth_khz = 8.0\n\
         error = { kind = \"threshold\", sinr_db = 6.5 }\nfading = { kind = \"rayleigh\" }\n",
    )
    .unwrap();
    assert_eq!(phy.error, ErrorModel::Threshold { sinr_db: 6.5 });
    assert_eq!(phy.fading, Fading::Rayleigh);
    let back: PhyConfig = toml::from_str(&toml::to_string(&phy).unwrap()).unwrap();
    assert_eq!(back, phy);

    let empty: PhyConfig = toml::from_str("").unwrap();
    assert_eq!(empty, PhyConfig::default());
    let fsk: PhyConfig = toml::from_str("error = { kind = \"fsk\" }").unwrap();
    assert_eq!(
        fsk.error,
        ErrorModel::Modulated {
            modulation: Modulation::Fsk
        }
    );
    let default_threshold: PhyConfig = toml::from_str("error = { kind = \"threshold\" }").unwrap();
    assert_eq!(
        default_threshold.error,
        ErrorModel::Threshold { sinr_db: 8.0 }
    );

    let water: WaterConfig = toml::from_str(
        "wind_m_s = 10.0\nshipping = 0.5\nspreading_k = 2.0\nnoise_band = { kind = \"carrier\" }\n",
    )
    .unwrap();
    assert_eq!(water.noise_band, NoiseBand::Carrier);
    let back: WaterConfig = toml::from_str(&toml::to_string(&water).unwrap()).unwrap();
    assert_eq!(back, water);
    assert_eq!(
        toml::from_str::<WaterConfig>("").unwrap(),
        WaterConfig::default()
    );

    for bad in [
        "carrier = 25.0",
        "error = { kind = \"bpsk\", sinr_db = 8.0 }",
        "fading = { kind = \"none\", k = 1 }",
        "error = { kind = \"ook\" }",
    ] {
        assert!(toml::from_str::<PhyConfig>(bad).is_err(), "{bad}");
    }
    for bad in ["wind = 1.0", "noise_band = { kind = \"carrier\", b = 1 }"] {
        assert!(toml::from_str::<WaterConfig>(bad).is_err(), "{bad}");
    }
}

proptest! {
    #[test]
    fn per_stays_a_probability_for_any_finite_input(
        sinr in -1e300f64..1e300,
        small_sinr in -200.0f64..200.0,
        bandwidth in -1e300f64..1e300,
        rate in proptest::option::of(-1e300f64..1e300),
        bits in any::<u64>(),
        threshold in -1e300f64..1e300,
        kind in 0usize..4,
    ) {
        let model = match kind {
            0 => ErrorModel::Threshold { sinr_db: threshold },
            1 => ErrorModel::Modulated { modulation: Modulation::Bpsk },
            2 => ErrorModel::Modulated { modulation: Modulation::Qpsk },
            _ => ErrorModel::Modulated { modulation: Modulation::Fsk },
        };
        for s in [sinr, small_sinr] {
            let p = per(&model, s, bandwidth, rate, bits);
            prop_assert!((0.0..=1.0).contains(&p), "PER {p} at {s} dB");
        }
    }
}

#[test]
fn schema_carries_ranges_and_defaults() {
    let s = serde_json::to_value(schemars::schema_for!(PhyConfig)).unwrap();
    let carrier = &s["properties"]["carrier_khz"];
    assert!(carrier.get("x-range").is_some(), "{carrier}");
    assert_eq!(carrier["default"], 25.0);
    assert!(s["properties"]["error"].get("default").is_some(), "{s}");
    let w = serde_json::to_value(schemars::schema_for!(WaterConfig)).unwrap();
    assert_eq!(w["properties"]["wind_m_s"]["default"], 1.0);
    assert!(w["properties"]["shipping"].get("x-range").is_some(), "{w}");
}
