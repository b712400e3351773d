use super::*;
use crate::config::{End, Setting};
use std::path::Path;
use std::path::PathBuf;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

fn set(s: &str) -> Setting {
    s.parse().unwrap()
}

const REGENERATE: &str =
    "cargo run -p murmur-launcher -- scenario reference > docs/scenario-reference.md";

#[test]
fn committed_reference_is_current() {
    let path = repo("docs/scenario-reference.md");
    let now = markdown();
    if std::env::var_os("MURMUR_WRITE_REFERENCE").is_some() {
        std::fs::write(&path, &now).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != now {
        let line = committed
            .lines()
            .zip(now.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| committed.lines().count().min(now.lines().count()));
        panic!(
            "{} is out of date (first difference at line {}):\n  committed: {:?}\n  generated: {:?}\nregenerate it with\n  {REGENERATE}\n(or run this test with MURMUR_WRITE_REFERENCE=1)",
            path.display(),
            line + 1,
            committed.lines().nth(line).unwrap_or("<end>"),
            now.lines().nth(line).unwrap_or("<end>"),
        );
    }
}

#[test]
fn every_optional_field_shows_its_default() {
    let missing: Vec<String> = fields()
        .into_iter()
        .filter(|f| f.default.is_empty())
        .map(|f| f.path)
        .collect();
    assert!(
        missing.is_empty(),
        "optional fields whose schema has no default (serde's skip_serializing_if drops it): \
         add #[schemars(extend(\"default\" = TYPE::default()))] to each: {missing:?}"
    );
}

#[test]
fn every_field_has_a_description() {
    let missing: Vec<String> = fields()
        .into_iter()
        .filter(|f| f.description.trim().is_empty())
        .map(|f| f.path)
        .collect();
    assert!(
        missing.is_empty(),
        "fields without a doc comment (the reference prints it): {missing:?}"
    );
}

#[test]
fn the_reference_lists_known_fields_with_their_ranges_and_defaults() {
    let all = fields();
    let get = |p: &str| {
        all.iter()
            .find(|f| f.path == p)
            .unwrap_or_else(|| panic!("{p} missing from the reference"))
    };
    let k = get("controller.kappa_1");
    assert_eq!((k.ty.as_str(), k.allowed.as_str()), ("float", "> 0"));
    assert_eq!(k.default, "required");
    let p = get("time.plant_step_s");
    assert_eq!((p.unit.as_str(), p.default.as_str()), ("s", "0.001"));
    let d = get("controller.performance.delta_1");
    assert_eq!(
        (d.ty.as_str(), d.allowed.as_str()),
        ("[float; 3]", "each (0, 1]")
    );
    let m = get("medium.kind");
    assert_eq!(m.default, "\"independent\"");
    assert!(m.allowed.contains("\"half-duplex-pair\""), "{m:?}");
    let g = get("medium.mac.guard_s");
    assert_eq!(g.default, "0.05");
    assert!(
        g.when.iter().any(|w| w == "medium.mac.kind = \"tdma\""),
        "{g:?}"
    );
    let l = get("links.actuator.custom.loss.p");
    assert_eq!(l.allowed, "[0, 1]");
    let preset = get("links.sensor.preset");
    assert!(preset.allowed.contains("\"whoi-psk5000\""), "{preset:?}");
    let o = get("vehicle.overrides");
    assert!(o.allowed.contains("y_vv"), "{o:?}");
}

/// The scenarios the range test starts from: a file and settings that make more variants
/// active. A field with a range that none of them reaches fails the test: add a setup.
fn setups() -> Vec<(PathBuf, Vec<Setting>)> {
    let paper = repo("scenarios/paper.toml");
    let acoustic = repo("scenarios/acoustic-1km.toml");
    // Issue 18's geometry and physical layer first: the scenarios' own phy tables (25 kHz)
    // would put the band's probes against the carrier.
    // The first base holds the modem's mounting offset, so `--set` can index its array
    // (absent from the file, it would have no element to set).
    let mut out = vec![(
        paper.clone(),
        vec![set("vehicle.modem_offset_m=[0.5, 0.0, -0.1]")],
    )];
    for link in ["sensor", "actuator"] {
        // Issue 18's geometry and physical layer: over the acoustic scenario's preset, and
        // in a custom link of the paper's scenario.
        // (carrier 100 kHz and band 1 kHz, so that each one's probes stay clear of the
        // other: the band may not exceed the carrier.)
        let station =
            set("station={ position_m = [1000.0, 0.0, 20.0], velocity_m_s = [0.0, 0.1, 0.0] }");
        out.push((
            acoustic.clone(),
            vec![
                station.clone(),
                set(&format!(
                    "links.{link}.propagation={{ kind = \"geometry\", design_range_m = 1000.0 }}"
                )),
                set(
                    "links.sensor.phy={ source_level_db = 185.0, carrier_khz = 100.0, bandwidth_khz = 1.0, error = { kind = \"threshold\", sinr_db = 8.0 } }",
                ),
                set(
                    "links.actuator.phy={ source_level_db = 185.0, carrier_khz = 100.0, bandwidth_khz = 1.0, error = { kind = \"threshold\", sinr_db = 8.0 } }",
                ),
                set("water={ wind_m_s = 5.0, shipping = 0.5, spreading_k = 1.5 }"),
            ],
        ));
        out.push((
            paper.clone(),
            vec![
                station.clone(),
                set(&format!(
                    "links.{link}.custom={{ bitrate_bps = 5000.0, min_frame_bytes = 256, \
                     propagation = {{ kind = \"geometry\", design_range_m = 1000.0 }}, \
                     phy = {{ source_level_db = 185.0, carrier_khz = 100.0, bandwidth_khz = 1.0, \
                     error = {{ kind = \"threshold\", sinr_db = 8.0 }} }} }}"
                )),
            ],
        ));
    }
    out.push((acoustic.clone(), vec![]));
    let on_paper = [
        "trigger.rule={ kind = \"time-triggered\", every = 2 }",
        "trigger.rule={ kind = \"fixed-threshold\", m = 1.0 }",
        "trigger.rule={ kind = \"relative-threshold\", delta = 0.5, m = 1.0 }",
        "trigger.rule={ kind = \"send-on-delta\", delta = [1.0, 1.0, 1.0] }",
        "sensor.trigger={ kind = \"period\", n = 2 }",
        "sensor.trigger={ kind = \"send-on-delta\", position_m = [1.0, 1.0, 1.0], attitude_rad = [0.1, 0.1, 0.1], velocity = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], max_interval_s = 1.0 }",
        "reference={ kind = \"line\", start_m = [40.0, 5.0, 5.0], velocity_m_s = [1.0, 0.0, 0.0] }",
        "reference={ kind = \"circle\", radius_m = 30.0, rate_rad_s = 0.1, centre_m = [0.0, 0.0], depth_m = 5.0 }",
        "vehicle.actuators={ enabled = true, thrust = { kind = \"limit\", max_n = 10.0 }, fins = { rate_limit_deg_s = 30.0 } }",
        "vehicle.actuators={ enabled = true, thrust = { kind = \"propeller\", rate_limit_rpm_s = 100.0 } }",
        "controller.model.actuators={ enabled = true, thrust = { kind = \"limit\", max_n = 10.0 }, fins = { rate_limit_deg_s = 30.0 } }",
        "controller.model.actuators={ enabled = true, thrust = { kind = \"propeller\", rate_limit_rpm_s = 100.0 } }",
        "environment.current={ velocity_ned_m_s = [0.1, 0.0, 0.0], gauss_markov = { time_constant_s = 10.0, sigma_m_s = [0.01, 0.01, 0.0] } }",
    ];
    for s in on_paper {
        out.push((paper.clone(), vec![set(s)]));
    }
    // Issue 17's options, on the predictor's scenario.
    for s in [
        "initial.trim={ duration_s = 20.0, speed_gains = [20.0, 2.0], depth_gains = [0.2, 0.01], \
         pitch_gains = [6.0, 8.0, 1.5], heading_gains = [3.0, 15.0, 0.3] }",
        "sensor.estimator={ kind = \"force\" }",
        "sensor.estimator={ kind = \"force\", water_track = { noise_m_s = 0.05, bias_m_s = 0.01, time_constant_s = 5.0 } }",
        "controller.compensation.tracking={ surge = [2.0, 20.0], pitch = [2.0, 15.0, 15.0], \
         yaw = [2.0, 15.0, 15.0], integral_time_s = 2.0, max_correction = [2.0, 5.0, 5.0] }",
        "controller.compensation.uncertainty={ velocity_m_s = 0.0, acceleration_m_s2 = 0.0 }",
        // Issue 19's fleet.
        "fleet={ vehicles = 2, offsets_m = [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]] }",
    ] {
        out.push((acoustic.clone(), vec![set(s)]));
    }
    for link in ["sensor", "actuator"] {
        out.push((
            paper.clone(),
            vec![set(&format!(
                "links.{link}.custom={{ bitrate_bps = 5000.0, max_payload_bytes = 256, \
                 propagation = {{ kind = \"range\", range_m = 1000.0 }}, \
                 jitter = {{ kind = \"uniform\", max_s = 0.01 }}, \
                 loss = {{ kind = \"bernoulli\", p = 0.1 }}, \
                 power = {{ tx_w = 1.0, rx_w = 1.0, idle_w = 1.0 }} }}"
            ))],
        ));
        out.push((
            paper.clone(),
            vec![set(&format!(
                "links.{link}.custom={{ propagation = {{ kind = \"fixed\", delay_s = 0.1 }}, \
                 loss = {{ kind = \"gilbert_elliott\", p_gb = 0.1, p_bg = 0.1, loss_good = 0.0, loss_bad = 0.5 }} }}"
            ))],
        ));
        for prop in [
            "{ kind = \"fixed\", delay_s = 0.667 }",
            "{ kind = \"range\", range_m = 1000.0, sound_speed_m_s = 1500.0 }",
        ] {
            out.push((
                paper.clone(),
                vec![set(&format!("links.{link}.propagation={prop}"))],
            ));
        }
    }
    out
}

fn toml_number(x: f64, integer: bool) -> String {
    if x.is_nan() {
        "nan".into()
    } else if integer {
        format!("{}", x as i64)
    } else {
        format!("{x:?}")
    }
}

/// An integer range's ends and the integers just outside them.
fn integer_probes(r: &Range) -> Vec<(f64, bool)> {
    let mut v = Vec::new();
    if let End::Closed(l) = r.lo {
        v.extend([(l, true), (l - 1.0, false)]);
    }
    if let End::Closed(h) = r.hi {
        v.extend([(h, true), (h + 1.0, false)]);
    }
    v
}

/// Every field with a range: its boundary values fed through the validation (as `--set`)
/// are accepted or rejected exactly as the reference says.
#[test]
fn reference_ranges_agree_with_the_validation() {
    let bases: Vec<(PathBuf, Vec<Setting>, Vec<String>)> = setups()
        .into_iter()
        .map(|(p, s)| {
            let (_, rows) = explain(&p, &s)
                .unwrap_or_else(|e| panic!("setup {} {s:?} must be valid: {e}", p.display()));
            let paths = rows.into_iter().map(|r| r.path).collect();
            (p, s, paths)
        })
        .collect();
    let mut checked = 0;
    let mut uncovered = Vec::new();
    for f in fields() {
        let Some(range) = f.range else { continue };
        let base = bases.iter().find(|(_, _, paths)| {
            paths
                .iter()
                .any(|p| *p == f.path || p.starts_with(&format!("{}.", f.path)))
        });
        let Some((file, settings, _)) = base else {
            uncovered.push(f.path.clone());
            continue;
        };
        let key = if f.ty.starts_with("[[") {
            format!("{}[0][0]", f.path)
        } else if f.ty.starts_with('[') {
            format!("{}[0]", f.path)
        } else if f.ty.starts_with("table of") {
            format!("{}.{}", f.path, f.keys.first().map_or("x", |k| k.as_str()))
        } else {
            f.path.clone()
        };
        let integer = f.ty == "integer";
        let probes = if integer {
            integer_probes(&range)
        } else {
            range.probes()
        };
        for (x, allowed) in probes {
            let probe = set(&format!("{key}={}", toml_number(x, integer)));
            let mut all = settings.clone();
            all.push(probe.clone());
            let result = Scenario::from_file_with(file, &all);
            let names_field = match &result {
                Ok(_) => false,
                Err(e) => e.to_string().contains(&f.path),
            };
            assert_eq!(
                !names_field,
                allowed,
                "{probe} on {} (+{settings:?}): the reference says {} ({range}), the validation said {:?}",
                file.display(),
                if allowed { "allowed" } else { "rejected" },
                result.err().map(|e| e.to_string())
            );
            checked += 1;
        }
    }
    assert!(
        uncovered.is_empty(),
        "fields with a range that no setup in setups() makes active (add one): {uncovered:?}"
    );
    println!("{checked} boundary probes agree with the validation");
    assert!(checked > 150, "only {checked} probes ran");
}

/// The converse: a float the reference shows without a range is not bounded by the
/// validation either (NaN passes), or the reference would say less than the validation.
#[test]
fn fields_without_a_range_are_not_bounded_by_the_validation() {
    let bases: Vec<(PathBuf, Vec<Setting>, Vec<String>)> = setups()
        .into_iter()
        .map(|(p, s)| {
            let (_, rows) = explain(&p, &s).unwrap();
            (p, s, rows.into_iter().map(|r| r.path).collect())
        })
        .collect();
    let mut unannotated = Vec::new();
    for f in fields() {
        if f.range.is_some() || !(f.ty == "float" || f.ty.starts_with("[float")) {
            continue;
        }
        let Some((file, settings, _)) = bases.iter().find(|(_, _, p)| p.contains(&f.path)) else {
            continue;
        };
        let key = if f.ty.starts_with('[') {
            format!("{}[0]", f.path)
        } else {
            f.path.clone()
        };
        let mut all = settings.clone();
        all.push(set(&format!("{key}=nan")));
        if let Err(e) = Scenario::from_file_with(file, &all) {
            if e.to_string().contains(&f.path) {
                unannotated.push(format!("{}: {e}", f.path));
            }
        }
    }
    assert!(
        unannotated.is_empty(),
        "the validation bounds these fields but the reference shows no range: give each the \
         #[schemars(extend(\"x-range\" = ...))] of the Range its validation checks:\n{}",
        unannotated.join("\n")
    );
}

/// Every value the scenario serialises is visited by `explain` (so by the reference): a
/// type whose schema and serde forms disagreed would leave a key out.
#[test]
fn explain_visits_every_serialised_value() {
    for (file, settings) in setups() {
        let (s, rows) = explain(&file, &settings).unwrap();
        let paths: Vec<String> = rows.iter().map(|r| r.path.clone()).collect();
        let mut leaves = Vec::new();
        json_leaves(&serde_json::to_value(&s).unwrap(), "", &mut leaves);
        for l in leaves {
            assert!(
                paths
                    .iter()
                    .any(|p| *p == l || l.starts_with(&format!("{p}."))),
                "{l} (of {} {settings:?}) is not explained",
                file.display()
            );
        }
        let reference: Vec<String> = fields().into_iter().map(|f| f.path).collect();
        for p in &paths {
            assert!(
                reference
                    .iter()
                    .any(|r| r == p || p.starts_with(&format!("{r}."))),
                "{p} is explained but not in the reference"
            );
        }
    }
}

fn json_leaves(v: &Value, path: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                json_leaves(x, &join(path, k), out);
            }
        }
        _ => out.push(path.to_string()),
    }
}

#[test]
fn explain_names_the_source_of_each_value() {
    let (s, rows) = explain(
        repo("scenarios/paper.toml"),
        &[set("controller.kappa_1=50"), set("initial.eta_m[1]=6.5")],
    )
    .unwrap();
    assert_eq!(s.controller.kappa_1, 50.0);
    let get = |p: &str| {
        rows.iter()
            .find(|r| r.path == p)
            .unwrap_or_else(|| panic!("{p} not explained"))
    };
    assert_eq!(
        get("controller.kappa_1").source,
        Source::Set("controller.kappa_1=50".into())
    );
    assert_eq!(get("controller.kappa_1").value, serde_json::json!(50.0));
    assert_eq!(get("time.sample_s").source, Source::File);
    assert_eq!(
        get("controller.compensation.commands").source,
        Source::Default
    );
    assert_eq!(
        get("controller.compensation.commands").value,
        serde_json::json!(19)
    );
    assert_eq!(get("medium.kind").source, Source::Default);
    assert_eq!(get("medium.kind").value, serde_json::json!("independent"));
    assert_eq!(
        get("initial.eta_m").source,
        Source::Mixed(vec!["initial.eta_m[1]=6.5".into()])
    );
    // A table replaced by a setting: what the setting leaves out is the default again.
    let (_, rows) = explain(
        repo("scenarios/acoustic-1km.toml"),
        &[set("controller.compensation={ kind = \"predictor\" }")],
    )
    .unwrap();
    let get = |p: &str| rows.iter().find(|r| r.path == p).unwrap();
    assert_eq!(get("controller.compensation.kind").source.label(), "--set");
    assert_eq!(
        get("controller.compensation.coverage_cycles").source,
        Source::Default
    );
    assert_eq!(get("links.sensor.preset").source, Source::File);
}

#[test]
fn explain_errors_name_the_file_and_the_field() {
    let e = explain(repo("scenarios/nope.toml"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.toml"), "{e}");
    let e = explain(
        repo("scenarios/paper.toml"),
        &[set("controller.kappa_1=-1")],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("controller.kappa_1") && e.contains("> 0"), "{e}");
}
