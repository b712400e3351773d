//! The run summary printed next to the paper's claims.

use murmur_common::trace::{RunStatus, Summary};
use std::fmt::Write;

/// Table 1 of the paper: steady-state MSE of s1, s2, s3 (t ≥ 10 s).
pub const PAPER_MSE: [f64; 3] = [0.0177, 0.0052, 4.0268e-4];
/// Section 4: events are 18.03% of the 12,000 samples.
pub const PAPER_EVENT_RATIO: f64 = 0.1803;

/// The funnel's line of the table: `held` (the horizon reached inside the funnel),
/// `left: sI at T s` (a violation), or `stopped at T s` (a run that ended early for
/// another reason, named on the status line: the funnel was not shown to hold).
pub fn funnel_word(s: &Summary) -> String {
    if s.held_to_horizon() {
        return "held".to_string();
    }
    match (&s.violation, &s.stop) {
        (Some(v), _) => format!("left: s{} at {:.3} s", v.axis, v.t),
        (None, Some(stop)) => format!("stopped at {:.3} s", stop.t_s),
        (None, None) => format!("stopped at {:.3} s", s.simulated_s),
    }
}

/// A plain-text table of the summary against the paper's claims.
pub fn tracking_table(s: &Summary) -> String {
    let mut o = String::new();
    let status = match s.status {
        RunStatus::Complete => "complete".to_string(),
        other => format!("{other:?}: {}", s.status_detail.clone().unwrap_or_default()),
    };
    let _ = writeln!(
        o,
        "scenario {}  trigger {}  status {status}",
        s.scenario, s.trigger
    );
    let _ = writeln!(o, "{:<34} {:>16} {:>16}", "quantity", "measured", "paper");
    let _ = writeln!(o, "{}", "-".repeat(68));
    let funnel = funnel_word(s);
    let _ = writeln!(
        o,
        "{:<34} {:>16} {:>16}",
        "funnel (Theorem 1 ii)", funnel, "held"
    );
    for (i, (mse, paper)) in s.mse.iter().zip(PAPER_MSE).enumerate() {
        let _ = writeln!(
            o,
            "{:<34} {:>16} {:>16.4e}",
            format!("MSE s{} (t >= {} s) [m^2]", i + 1, s.steady_state_from_s),
            mse.map_or("-".to_string(), |m| format!("{m:.4e}")),
            paper
        );
    }
    let _ = writeln!(
        o,
        "{:<34} {:>16} {:>16}",
        "events / samples",
        format!("{} / {}", s.events, s.samples),
        "2164 / 12000"
    );
    let _ = writeln!(
        o,
        "{:<34} {:>15.2}% {:>15.2}%",
        "event ratio",
        100.0 * s.event_ratio,
        100.0 * PAPER_EVENT_RATIO
    );
    let fmt_opt = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.4}"));
    let zeno = match s.min_inter_event_s {
        Some(m) if m > 0.0 => "> 0",
        _ => "-",
    };
    let _ = writeln!(
        o,
        "{:<34} {:>16} {:>16}",
        "min inter-event time [s] (no Zeno)",
        fmt_opt(s.min_inter_event_s),
        zeno.replace('-', "> 0")
    );
    let _ = writeln!(
        o,
        "{:<34} {:>16} {:>16}",
        "mean inter-event time [s]",
        fmt_opt(s.mean_inter_event_s),
        "-"
    );
    let _ = writeln!(
        o,
        "{:<34} {:>16} {:>16}",
        "peak |tauX| [N], |tauM|, |tauN| [N m]",
        format!(
            "{:.1} {:.1} {:.1}",
            s.peak_tau[0], s.peak_tau[1], s.peak_tau[2]
        ),
        "-"
    );
    let _ = writeln!(
        o,
        "{:<34} {:>16.4} {:>16}",
        "peak |roll| [rad]", s.peak_roll_rad, "not shown"
    );
    o
}

/// A plain-text table of both links' traffic.
pub fn bandwidth_table(s: &Summary) -> String {
    let mut o = String::new();
    let Some(links) = &s.links else {
        return o;
    };
    let _ = writeln!(o);
    let _ = writeln!(
        o,
        "{:<30} {:>18} {:>18}",
        "link", "sensor (up)", "actuator (down)"
    );
    let _ = writeln!(o, "{}", "-".repeat(68));
    let (a, b) = (&links.sensor, &links.actuator);
    let row = |o: &mut String, name: &str, x: String, y: String| {
        let _ = writeln!(o, "{name:<30} {x:>18} {y:>18}");
    };
    row(&mut o, "channel", a.channel.clone(), b.channel.clone());
    if !links.medium.is_empty() && links.medium != "independent" {
        let _ = writeln!(o, "{:<30} {:>37}", "medium", links.medium);
    }
    let n = |v: u64| v.to_string();
    row(
        &mut o,
        "offered",
        n(a.report.stats.offered),
        n(b.report.stats.offered),
    );
    row(
        &mut o,
        "sent",
        n(a.report.stats.sent),
        n(b.report.stats.sent),
    );
    row(
        &mut o,
        "sent / time-triggered [%]",
        format!("{:.2}", a.percent_of_time_triggered),
        format!("{:.2}", b.percent_of_time_triggered),
    );
    row(
        &mut o,
        "lost",
        n(a.report.stats.lost.total),
        n(b.report.stats.lost.total),
    );
    if !links.medium.is_empty() && links.medium != "independent" {
        row(
            &mut o,
            "  of which deaf (half-duplex)",
            n(a.report.stats.lost.deaf),
            n(b.report.stats.lost.deaf),
        );
    }
    let (pa, pb) = (a.report.path.as_ref(), b.report.path.as_ref());
    if pa.or(pb).is_some_and(|p| p.sinr_db.is_some()) {
        row(
            &mut o,
            "  of which to the SNR",
            n(a.report.stats.lost.snr),
            n(b.report.stats.lost.snr),
        );
    }
    let spread =
        |p: Option<&murmur_common::channel::PathSummary>,
         f: fn(&murmur_common::channel::PathSummary) -> Option<murmur_common::channel::Spread>,
         d: usize| {
            p.and_then(f).map_or("-".into(), |s| {
                format!("{:.d$}/{:.d$}/{:.d$}", s.min, s.mean, s.max)
            })
        };
    if pa.or(pb).is_some() {
        row(
            &mut o,
            "range min/mean/max [m]",
            spread(pa, |p| p.range_m, 0),
            spread(pb, |p| p.range_m, 0),
        );
    }
    if pa.or(pb).is_some_and(|p| p.sinr_db.is_some()) {
        row(
            &mut o,
            "SINR min/mean/max [dB]",
            spread(pa, |p| p.sinr_db, 1),
            spread(pb, |p| p.sinr_db, 1),
        );
    }
    let (oa, ob) = (a.report.stats.slot_overruns, b.report.stats.slot_overruns);
    if oa + ob > 0 {
        row(&mut o, "TDMA slot overruns", n(oa), n(ob));
    }
    row(
        &mut o,
        "queue-dropped (overflow/replaced)",
        format!(
            "{}/{}",
            a.report.stats.queue_dropped.overflow, a.report.stats.queue_dropped.replaced
        ),
        format!(
            "{}/{}",
            b.report.stats.queue_dropped.overflow, b.report.stats.queue_dropped.replaced
        ),
    );
    row(
        &mut o,
        "delivered",
        n(a.report.stats.delivered),
        n(b.report.stats.delivered),
    );
    row(
        &mut o,
        "unsent / in flight at the end",
        format!("{}/{}", a.report.stats.unsent, a.report.stats.in_flight),
        format!("{}/{}", b.report.stats.unsent, b.report.stats.in_flight),
    );
    row(
        &mut o,
        "stale discarded",
        n(a.stale_discarded),
        n(b.stale_discarded),
    );
    row(
        &mut o,
        "payload bytes",
        n(a.report.stats.payload_bytes),
        n(b.report.stats.payload_bytes),
    );
    row(
        &mut o,
        "on-air bits",
        n(a.report.stats.air_bits),
        n(b.report.stats.air_bits),
    );
    row(
        &mut o,
        "airtime [s] / utilisation",
        format!(
            "{:.2} / {:.3}",
            a.report.stats.airtime.as_secs_f64(),
            a.report.utilisation
        ),
        format!(
            "{:.2} / {:.3}",
            b.report.stats.airtime.as_secs_f64(),
            b.report.utilisation
        ),
    );
    row(
        &mut o,
        "mean / peak(1 s) bit rate [bps]",
        format!("{:.0} / {:.0}", a.report.mean_bps, a.report.peak_bps_1s),
        format!("{:.0} / {:.0}", b.report.mean_bps, b.report.peak_bps_1s),
    );
    let lat = |l: &Option<murmur_common::channel::LatencySummary>| {
        l.as_ref().map_or("-".to_string(), |l| {
            format!("{:.3}/{:.3}/{:.3}", l.min, l.mean, l.max)
        })
    };
    row(
        &mut o,
        "latency min/mean/max [s]",
        lat(&a.report.latency_s),
        lat(&b.report.latency_s),
    );
    let energy = |e: &Option<murmur_common::channel::Energy>| {
        e.as_ref()
            .map_or("-".to_string(), |e| format!("{:.1} / {:.2}", e.tx, e.rx))
    };
    row(
        &mut o,
        "energy tx / rx [J]",
        energy(&a.report.energy_j),
        energy(&b.report.energy_j),
    );
    let z = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
    row(
        &mut o,
        "bytes handed to Zenoh",
        z(a.zenoh_bytes),
        z(b.zenoh_bytes),
    );
    o
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use murmur_common::funnel::Side;
    use murmur_common::time::SimTime;
    use murmur_common::trace::SummaryBuilder;

    fn ended(status: RunStatus, violate: bool) -> Summary {
        let mut b = SummaryBuilder::new("t", "paper", SimTime::ZERO, SimTime::from_millis(5));
        if violate {
            b.violate(SimTime::from_millis(1250), 1, Side::Upper);
        }
        let mut s = b.finish(status, Some("why".into()));
        if let Some(stop) = s.stop.as_mut() {
            stop.t_s = 2.865;
        }
        s
    }

    #[test]
    fn the_funnel_line_says_held_only_for_a_run_that_reached_its_horizon() {
        assert_eq!(funnel_word(&ended(RunStatus::Complete, false)), "held");
        assert_eq!(
            funnel_word(&ended(RunStatus::FunnelViolation, true)),
            "left: s2 at 1.250 s"
        );
        for status in [
            RunStatus::Diverged,
            RunStatus::Incomplete,
            RunStatus::Interrupted,
        ] {
            let s = ended(status, false);
            assert_eq!(funnel_word(&s), "stopped at 2.865 s", "{status:?}");
            assert!(tracking_table(&s).contains("stopped at 2.865 s"));
        }
    }
}
