//! The run summary printed next to the paper's claims.

use murmur_common::trace::{RunStatus, Summary};
use std::fmt::Write;

/// Table 1 of the paper: steady-state MSE of s1, s2, s3 (t ≥ 10 s).
pub const PAPER_MSE: [f64; 3] = [0.0177, 0.0052, 4.0268e-4];
/// Section 4: events are 18.03% of the 12,000 samples.
pub const PAPER_EVENT_RATIO: f64 = 0.1803;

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
    let funnel = if s.funnel_held {
        "held".to_string()
    } else {
        match &s.violation {
            Some(v) => format!("left: s{} at {:.3} s", v.axis, v.t),
            None => "left".to_string(),
        }
    };
    let _ = writeln!(
        o,
        "{:<34} {:>16} {:>16}",
        "funnel (Theorem 1 ii)", funnel, "held"
    );
    for (i, (mse, paper)) in s.mse.iter().zip(PAPER_MSE).enumerate() {
        let _ = writeln!(
            o,
            "{:<34} {:>16.4e} {:>16.4e}",
            format!("MSE s{} (t >= {} s) [m^2]", i + 1, s.steady_state_from_s),
            mse,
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
