//! The Zenoh configuration of a node: an optional `--zenoh-config` file (authentication,
//! access control, TLS), with murmur's own settings applied over it.
//!
//! murmur sets, whatever the file says: peer mode; a short connect retry (50 ms growing
//! to 500 ms, instead of Zenoh's 1 s to 4 s); multicast scouting as `--no-multicast-scouting`
//! asks; and the low-latency unicast transport with QoS off (it requires that), which
//! halves the round trip of the lockstep. The `--connect` and `--listen` endpoints, when
//! given, replace the file's. With neither `--listen` nor a file, a node with
//! `--no-multicast-scouting` listens nowhere (Zenoh's default would listen on every
//! interface, on a random port).

use super::args::NodeArgs;
use super::error::{zenoh_err, NetError};

/// murmur's settings for `args`, as (Zenoh configuration key, JSON value) pairs in the
/// order they are applied over the file (or Zenoh's defaults).
pub fn murmur_settings(args: &NodeArgs) -> Vec<(&'static str, serde_json::Value)> {
    use serde_json::json;
    let mut v = vec![
        ("mode", json!("peer")),
        (
            "connect/retry",
            json!({
                "period_init_ms": 50,
                "period_max_ms": 500,
                "period_increase_factor": 1.5,
            }),
        ),
        (
            "scouting/multicast/enabled",
            json!(!args.no_multicast_scouting),
        ),
        ("transport/unicast/lowlatency", json!(true)),
        ("transport/unicast/qos/enabled", json!(false)),
    ];
    if !args.connect.is_empty() || args.zenoh_config.is_none() {
        v.push(("connect/endpoints", json!(args.connect)));
    }
    if !args.listen.is_empty() {
        v.push(("listen/endpoints", json!(args.listen)));
    } else if args.zenoh_config.is_none() && args.no_multicast_scouting {
        v.push(("listen/endpoints", json!([])));
    }
    v
}

/// The Zenoh configuration of a node: the `--zenoh-config` file (or Zenoh's defaults)
/// with [`murmur_settings`] over it, after checking each command-line endpoint so that
/// an error names the bad one.
pub fn zenoh_config(args: &NodeArgs) -> Result<zenoh::Config, NetError> {
    for (flag, list) in [("connect", &args.connect), ("listen", &args.listen)] {
        for e in list {
            e.parse::<zenoh::config::EndPoint>()
                .map_err(|err| NetError::Endpoint {
                    flag,
                    endpoint: e.clone(),
                    reason: err.to_string(),
                })?;
        }
    }
    let mut cfg = match &args.zenoh_config {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| NetError::ZenohConfigFile {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    for (key, value) in murmur_settings(args) {
        cfg.insert_json5(key, &value.to_string())
            .map_err(zenoh_err(format!(
                "setting {key} = {value} in the Zenoh configuration"
            )))?;
    }
    Ok(cfg)
}

/// The Zenoh configuration of a node of a fleet ([`zenoh_config`], with Zenoh's gossip
/// scouting off). A fleet is a star: every plant and controller connects to the station
/// (and to `--connect`'s endpoints), and none needs to learn of the others. With gossip on,
/// each plant learnt of the others from the station and tried to reach them, and in 4 runs
/// out of 5 the station's first probe of the last plant waited 0.5 s for its queryable
/// (`murmur bench --case fleet-4`).
pub fn fleet_zenoh_config(args: &NodeArgs) -> Result<zenoh::Config, NetError> {
    let mut cfg = zenoh_config(args)?;
    cfg.insert_json5("scouting/gossip/enabled", "false")
        .map_err(zenoh_err(
            "setting scouting/gossip/enabled = false in the Zenoh configuration",
        ))?;
    Ok(cfg)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_node_learns_no_peers_by_gossip() {
        let mut a = NodeArgs::new("s.toml");
        a.connect = vec!["tcp/127.0.0.1:7447".into()];
        let on = zenoh_config(&a).unwrap();
        let off = fleet_zenoh_config(&a).unwrap();
        // Unset is Zenoh's default: gossip on.
        assert_ne!(on.get_json("scouting/gossip/enabled").unwrap(), "false");
        assert_eq!(off.get_json("scouting/gossip/enabled").unwrap(), "false");
        assert_eq!(
            on.get_json("connect/endpoints").unwrap(),
            off.get_json("connect/endpoints").unwrap()
        );
    }

    #[test]
    fn config_has_endpoints_scouting_and_transport() {
        let mut a = NodeArgs::new("s.toml");
        a.connect = vec!["tcp/127.0.0.1:17447".into()];
        a.listen = vec!["tcp/127.0.0.1:17448".into(), "tcp/127.0.0.1:17449".into()];
        a.no_multicast_scouting = true;
        let cfg = zenoh_config(&a).unwrap();
        assert_eq!(cfg.get_json("mode").unwrap(), "\"peer\"");
        let listen = cfg.get_json("listen/endpoints").unwrap();
        assert!(listen.contains("tcp/127.0.0.1:17448"), "{listen}");
        assert!(listen.contains("tcp/127.0.0.1:17449"), "{listen}");
        let connect = cfg.get_json("connect/endpoints").unwrap();
        assert!(connect.contains("tcp/127.0.0.1:17447"), "{connect}");
        assert_eq!(cfg.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(
            cfg.get_json("transport/unicast/lowlatency").unwrap(),
            "true"
        );
        assert_eq!(
            cfg.get_json("transport/unicast/qos/enabled").unwrap(),
            "false"
        );
        let retry = cfg.get_json("connect/retry").unwrap();
        assert!(retry.contains("\"period_init_ms\":50"), "{retry}");

        // Scouting stays on unless asked, and then Zenoh's default listeners stay too.
        let b = NodeArgs::new("s.toml");
        let cfg = zenoh_config(&b).unwrap();
        assert_eq!(cfg.get_json("scouting/multicast/enabled").unwrap(), "true");
        assert!(!murmur_settings(&b)
            .iter()
            .any(|(k, _)| *k == "listen/endpoints"));
        // Without scouting and without --listen: no listener at all.
        let mut c = NodeArgs::new("s.toml");
        c.no_multicast_scouting = true;
        let cfg = zenoh_config(&c).unwrap();
        assert_eq!(cfg.get_json("listen/endpoints").unwrap(), "[]");
    }

    #[test]
    fn a_config_file_is_merged_under_murmurs_settings_and_the_command_line() {
        let dir = std::env::temp_dir().join(format!("murmur-zcfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("z.json5");
        std::fs::write(
            &file,
            r#"{
  // a comment, as JSON5 allows
  mode: "client",
  listen: { endpoints: ["tcp/127.0.0.1:27447"] },
  connect: { endpoints: ["tcp/127.0.0.1:27448"] },
  transport: { unicast: { lowlatency: false, max_links: 3 } },
  access_control: { enabled: true, default_permission: "allow" },
}"#,
        )
        .unwrap();
        let mut a = NodeArgs::new("s.toml");
        a.zenoh_config = Some(file.clone());
        a.no_multicast_scouting = true;
        let cfg = zenoh_config(&a).unwrap();
        // murmur's settings win...
        assert_eq!(cfg.get_json("mode").unwrap(), "\"peer\"");
        assert_eq!(
            cfg.get_json("transport/unicast/lowlatency").unwrap(),
            "true"
        );
        // ... the file's other settings and endpoints stay ...
        assert_eq!(cfg.get_json("transport/unicast/max_links").unwrap(), "3");
        assert_eq!(cfg.get_json("access_control/enabled").unwrap(), "true");
        assert!(cfg
            .get_json("listen/endpoints")
            .unwrap()
            .contains("127.0.0.1:27447"));
        assert!(cfg
            .get_json("connect/endpoints")
            .unwrap()
            .contains("127.0.0.1:27448"));
        // ... unless the command line gives endpoints.
        a.listen = vec!["tcp/127.0.0.1:27449".into()];
        a.connect = vec!["tcp/127.0.0.1:27450".into()];
        let cfg = zenoh_config(&a).unwrap();
        let listen = cfg.get_json("listen/endpoints").unwrap();
        assert!(
            listen.contains("27449") && !listen.contains("27447"),
            "{listen}"
        );
        let connect = cfg.get_json("connect/endpoints").unwrap();
        assert!(
            connect.contains("27450") && !connect.contains("27448"),
            "{connect}"
        );
        // A missing or broken file is named.
        a.zenoh_config = Some(dir.join("nope.json5"));
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(
            e.contains("--zenoh-config") && e.contains("nope.json5"),
            "{e}"
        );
        std::fs::write(&file, "{ mode: ").unwrap();
        a.zenoh_config = Some(file);
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("z.json5"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_endpoints_are_named() {
        let mut a = NodeArgs::new("s.toml");
        a.listen = vec!["nonsense".into()];
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("--listen") && e.contains("\"nonsense\""), "{e}");
        let mut a = NodeArgs::new("s.toml");
        a.connect = vec!["tcp/127.0.0.1:1".into(), "bogus".into()];
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("--connect") && e.contains("\"bogus\""), "{e}");
    }
}
