//! Two hosts for real: the plant and the controller in two network namespaces joined by
//! a veth pair (10.199.0.1/30 and 10.199.0.2/30, made by the test and removed after it,
//! also on failure), with the README's two-host recipe: bind to the interface's address
//! and use the docs/secure configurations. The run equals the loopback (in-process) run
//! byte for byte; a 2 s outage of the link, shorter than the peer timeout, changes
//! nothing; a 3 s outage with a 1 s peer timeout stops both nodes with partial outputs
//! and exit code 2.
//!
//! Needs root and `ip` (iproute2); elsewhere each test says why it skips and passes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::keys::Role;
use murmur_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

const RUN_TIMEOUT: Duration = Duration::from_secs(300);
const PLANT_ADDR: &str = "10.199.0.1";
const CONTROLLER_ADDR: &str = "10.199.0.2";

/// Two network namespaces joined by a veth pair, deleted on drop.
struct Namespaces {
    ns: [String; 2],
    veth: [String; 2],
}

fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("`ip` could not be run ({e}); install iproute2"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        ))
    }
}

impl Namespaces {
    /// Names unique to this test process and call, so parallel runs never collide.
    fn create() -> Result<Self, String> {
        static N: AtomicU32 = AtomicU32::new(0);
        let tag = format!(
            "{}{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let me = Self {
            ns: [format!("murmur{tag}p"), format!("murmur{tag}c")],
            veth: [format!("mv{tag}p"), format!("mv{tag}c")],
        };
        ip(&["netns", "add", &me.ns[0]])?;
        // From here on, drop removes whatever was made.
        ip(&["netns", "add", &me.ns[1]])?;
        ip(&[
            "link",
            "add",
            &me.veth[0],
            "type",
            "veth",
            "peer",
            "name",
            &me.veth[1],
        ])?;
        for (i, addr) in [PLANT_ADDR, CONTROLLER_ADDR].iter().enumerate() {
            ip(&["link", "set", &me.veth[i], "netns", &me.ns[i]])?;
            ip(&[
                "-n",
                &me.ns[i],
                "addr",
                "add",
                &format!("{addr}/30"),
                "dev",
                &me.veth[i],
            ])?;
            ip(&["-n", &me.ns[i], "link", "set", &me.veth[i], "up"])?;
            ip(&["-n", &me.ns[i], "link", "set", "lo", "up"])?;
        }
        // `ip netns exec` also needs to mount /sys in the namespace: check it can.
        ip(&["netns", "exec", &me.ns[0], "true"])?;
        Ok(me)
    }

    /// Brings the plant's end of the link down or up.
    fn link(&self, up: bool) {
        ip(&[
            "-n",
            &self.ns[0],
            "link",
            "set",
            &self.veth[0],
            if up { "up" } else { "down" },
        ])
        .unwrap();
    }

    /// Starts `exe args…` in namespace `i` (0: the plant's, 1: the controller's).
    fn exec(&self, i: usize, exe: &Path, args: &[String], log: &Path) -> Proc {
        let mut a = vec![
            "netns".to_string(),
            "exec".into(),
            self.ns[i].clone(),
            exe.display().to_string(),
        ];
        a.extend(args.iter().cloned());
        Proc::spawn(
            &format!("{} in {}", exe.display(), self.ns[i]),
            Path::new("ip"),
            &a,
            log,
        )
    }

    /// Starts node `role` (`args` as [`NodeArgs::to_vec`]) in its namespace.
    fn spawn(&self, role: Role, node: &NodeArgs) -> Proc {
        let ns = &self.ns[usize::from(role == Role::Controller)];
        let mut args = vec![
            "netns".to_string(),
            "exec".into(),
            ns.clone(),
            node_bin(role).display().to_string(),
        ];
        args.extend(node.to_vec());
        std::fs::create_dir_all(&node.out).unwrap();
        Proc::spawn(
            &format!("{role} in {ns}"),
            Path::new("ip"),
            &args,
            &node.out.join(format!("{role}.log")),
        )
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth end in it (and so its peer).
        for ns in &self.ns {
            let _ = ip(&["netns", "del", ns]);
        }
        let _ = ip(&["link", "del", &self.veth[0]]);
    }
}

/// The namespaces, or `None` after saying why the test skips.
fn namespaces(test: &str) -> Option<Namespaces> {
    match Namespaces::create() {
        Ok(n) => Some(n),
        Err(why) => {
            eprintln!(
                "SKIPPED {test}: network namespaces cannot be made here ({why}); \
                 this test needs root and iproute2"
            );
            None
        }
    }
}

/// The README's two-host recipe: the docs/secure configurations (the plant's dictionary
/// path made absolute), the plant listening on its interface's address.
fn recipe(tmp: &TempDir, extra: &[&str], plant_extra: &[&str]) -> (NodeArgs, NodeArgs) {
    let secure = workspace_root().join("docs/secure");
    let pcfg = tmp.path().join("plant.json5");
    let text = std::fs::read_to_string(secure.join("plant.json5"))
        .unwrap()
        .replace(
            "docs/secure/plant.credentials",
            &secure.join("plant.credentials").display().to_string(),
        );
    std::fs::write(&pcfg, text).unwrap();
    let ccfg: PathBuf = secure.join("controller.json5");
    let endpoint = format!("tcp/{PLANT_ADDR}:7447");
    let common: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    let mut pe = common.clone();
    pe.extend(["--zenoh-config".into(), pcfg.display().to_string()]);
    pe.extend(plant_extra.iter().map(|s| s.to_string()));
    let plant = NodeArgs {
        config: write_scenario(tmp.path(), "paper.toml", &paper_scenario()),
        listen: vec![endpoint.clone()],
        connect: vec![],
        run_id: run_id("netns"),
        out: tmp.sub("net"),
        extra: pe,
    };
    let mut ce = common;
    ce.extend(["--zenoh-config".into(), ccfg.display().to_string()]);
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint],
        extra: ce,
        ..plant.clone()
    };
    (plant, ctl)
}

#[test]
fn plant_and_controller_on_two_network_hosts_equal_the_loopback_run() {
    let Some(ns) = namespaces("plant_and_controller_on_two_network_hosts_equal_the_loopback_run")
    else {
        return;
    };
    let tmp = TempDir::new("netns-equal");
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let (pa, ca) = recipe(&tmp, &[], &[]);
    let mut procs = [ns.spawn(Role::Plant, &pa), ns.spawn(Role::Controller, &ca)];
    for p in procs.iter_mut() {
        let st = p.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", p.log_tail(30));
    }
    let got = assemble_node_outputs(&s, &pa.out);
    assert_same_run("plant and controller on two hosts", &got, &want);
}

/// Runs the paced recipe with the link down from 3 s to 3 s + `outage` after the start.
fn with_outage(
    tag: &str,
    outage: Duration,
    peer_timeout: &str,
) -> Option<(TempDir, [Proc; 2], NodeArgs, Instant)> {
    let ns = namespaces(tag)?;
    let tmp = TempDir::new(tag);
    // 60 s at 5x real time: 12 s, so the outage is mid-run.
    let (pa, ca) = recipe(&tmp, &["--peer-timeout", peer_timeout], &["--realtime=5"]);
    let mut procs = [ns.spawn(Role::Plant, &pa), ns.spawn(Role::Controller, &ca)];
    std::thread::sleep(Duration::from_secs(3));
    for p in procs.iter_mut() {
        assert!(
            p.try_status().is_none(),
            "a node ended before the outage:\n{}",
            p.log_tail(20)
        );
    }
    ns.link(false);
    std::thread::sleep(outage);
    ns.link(true);
    let back = Instant::now();
    for p in procs.iter_mut() {
        p.wait(RUN_TIMEOUT);
    }
    drop(ns);
    Some((tmp, procs, pa, back))
}

#[test]
fn a_2_s_link_outage_shorter_than_the_peer_timeout_changes_nothing() {
    let Some((tmp, mut procs, pa, _)) = with_outage(
        "a_2_s_link_outage_shorter_than_the_peer_timeout_changes_nothing",
        Duration::from_secs(2),
        "5",
    ) else {
        return;
    };
    for p in procs.iter_mut() {
        let st = p.try_status().unwrap();
        assert!(st.success(), "a node failed ({st}):\n{}", p.log_tail(30));
    }
    let s = paper_scenario();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let got = assemble_node_outputs(&s, &pa.out);
    assert_same_run("a run over a link down for 2 s", &got, &want);
}

#[test]
fn a_3_s_outage_longer_than_the_peer_timeout_stops_both_nodes_with_exit_2() {
    let Some((_tmp, mut procs, pa, _)) = with_outage(
        "a_3_s_outage_longer_than_the_peer_timeout_stops_both_nodes_with_exit_2",
        Duration::from_secs(3),
        "1",
    ) else {
        return;
    };
    for (p, role) in procs.iter_mut().zip([Role::Plant, Role::Controller]) {
        let st = p.try_status().unwrap();
        assert_eq!(
            st.code(),
            Some(2),
            "the {role} exits 2 ({st}):\n{}",
            p.log_tail(20)
        );
        let side = read_side_json(&pa.out, role);
        assert_eq!(side["end"]["status"], "incomplete", "{role}.json: {side}");
        let rows = csv_rows(&pa.out.join(format!("{role}.csv")));
        assert!(rows > 0 && rows < 12_000, "{role}.csv: {rows} rows");
    }
}

/// A fleet over two hosts (issue 19): the four plants of `fleet-4` (20 s) in one namespace,
/// the station (`murmur station`: the medium and every controller) in the other, started
/// by hand as the docs say; the fleet's folder equals the loopback in-process run byte for
/// byte.
#[test]
fn a_fleet_with_its_vehicles_on_one_host_and_its_station_on_another_equals_the_loopback_run() {
    let Some(ns) = namespaces(
        "a_fleet_with_its_vehicles_on_one_host_and_its_station_on_another_equals_the_loopback_run",
    ) else {
        return;
    };
    let tmp = TempDir::new("netns-fleet");
    let fleet = workspace_root()
        .join("scenarios/fleet-4.toml")
        .display()
        .to_string();
    let sets: Vec<String> = ["time.horizon_s=20.0", "time.steady_state_from_s=5.0"]
        .iter()
        .flat_map(|s| ["--set".to_string(), s.to_string()])
        .collect();
    let want = tmp.sub("in-process");
    let mut a: Vec<String> = vec!["run".into(), fleet.clone(), "--in-process".into()];
    a.extend(sets.iter().cloned());
    a.extend(
        ["--no-plot", "--no-mcap", "-o"]
            .iter()
            .map(|s| s.to_string()),
    );
    a.push(want.display().to_string());
    let mut p = Proc::spawn(
        "in-process",
        &bin("murmur"),
        &a,
        &tmp.path().join("in-process.log"),
    );
    assert!(p.wait(RUN_TIMEOUT).success(), "{}", p.log_tail(30));

    let id = run_id("netns-fleet");
    let station_endpoint = format!("tcp/{CONTROLLER_ADDR}:7447");
    let got = tmp.sub("station");
    let mut sa: Vec<String> = vec![
        "station".into(),
        fleet.clone(),
        "-l".into(),
        station_endpoint.clone(),
        "--run-id".into(),
        id.clone(),
        "--no-plot".into(),
        "--no-mcap".into(),
        "-o".into(),
        got.display().to_string(),
    ];
    sa.extend(sets.iter().cloned());
    let mut station = ns.exec(1, &bin("murmur"), &sa, &tmp.path().join("station.log"));
    let mut plants: Vec<Proc> = (0..4)
        .map(|k| {
            let mut pa: Vec<String> = vec![
                "-c".into(),
                fleet.clone(),
                "--fleet-vehicle".into(),
                k.to_string(),
                "-e".into(),
                station_endpoint.clone(),
                "--no-multicast-scouting".into(),
                "--run-id".into(),
                id.clone(),
                "--out".into(),
                tmp.sub(&format!("plant-{k}")).display().to_string(),
            ];
            pa.extend(sets.iter().cloned());
            ns.exec(
                0,
                &node_bin(Role::Plant),
                &pa,
                &tmp.path().join(format!("plant-{k}.log")),
            )
        })
        .collect();
    let st = station.wait(RUN_TIMEOUT);
    assert!(
        st.success(),
        "the station failed ({st}):\n{}",
        station.log_tail(30)
    );
    for (k, p) in plants.iter_mut().enumerate() {
        let st = p.wait(RUN_TIMEOUT);
        assert!(st.success(), "plant {k} failed ({st}):\n{}", p.log_tail(30));
    }
    let mut files = vec!["summary.json".to_string(), "fleet-links.csv".to_string()];
    for k in 0..4 {
        files.push(format!("vehicle-{k}/trace.csv"));
        files.push(format!("vehicle-{k}/links.csv"));
    }
    for f in &files {
        let a = std::fs::read(want.join(f)).unwrap();
        assert!(!a.is_empty(), "{f}");
        assert_eq!(
            a,
            std::fs::read(got.join(f)).unwrap(),
            "{f} differs across the two hosts"
        );
    }
}
