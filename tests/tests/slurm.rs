//! The cluster recipe of `docs/slurm.md` on a real Slurm: the test starts a single-node
//! cluster of its own (munged, slurmctld and slurmd in the foreground, configured in a
//! temporary folder, no systemd, no cgroups), submits the doc's `roa.sbatch` job array and
//! its dependent `merge.sbatch` with the doc's own submit commands, scaled down to a few
//! runs, waits for them (every wait bounded), and checks that the merged `grid.csv` equals,
//! byte for byte, the unsharded sweep's (and `runs.csv` its rows).
//!
//! The scripts are read from `docs/slurm.md` itself, so the doc cannot drift from what runs;
//! the scale-down edits (array size, CPUs per task, draws, horizon) each must match the doc
//! exactly once, or the test fails naming the edit.
//!
//! The node's CPUs and memory are what `slurmd -C` reports for this machine. Every daemon
//! is shut down at the end, also when the test fails ([`Cluster`]'s drop: the jobs are
//! cancelled, `scontrol shutdown` asked, and whatever is still running killed).
//!
//! Needs root and Debian's `slurm-wlm` and `munge` (`.ci/run` installs them); elsewhere
//! the test says why it skips and passes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_tests::*;
use std::collections::BTreeMap;
use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Upper bound on the daemons' start (each of munged, slurmctld, slurmd).
const START_TIMEOUT: Duration = Duration::from_secs(30);
/// Upper bound on the array and the merge, from submission to the merge's end.
const JOBS_TIMEOUT: Duration = Duration::from_secs(180);
/// Upper bound on one client command (`sbatch`, `scontrol`, …) or the unsharded sweep.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(120);

/// The array's size in the scaled-down recipe.
const TASKS: usize = 3;
/// Monte-Carlo draws of the scaled-down study (2 per task).
const DRAWS: usize = 6;

/// The programs the test runs, found in `PATH`, `/usr/sbin` or `/sbin`.
const PROGRAMS: [&str; 7] = [
    "munged",
    "slurmctld",
    "slurmd",
    "sbatch",
    "scontrol",
    "scancel",
    "bash",
];

/// Where `name` is, if it is installed.
fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/sbin")])
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// The effective user id, from `/proc/self/status` (`Uid: real effective saved fs`).
fn euid() -> Option<u32> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Uid:"))?;
    line.split_whitespace().nth(2)?.parse().ok()
}

/// Why the test cannot run here, if it cannot.
fn skip_reason() -> Option<String> {
    if euid() != Some(0) {
        return Some(
            "not root (slurmd runs jobs as their user and needs root; CI runs as root)".into(),
        );
    }
    let missing: Vec<&str> = PROGRAMS
        .iter()
        .copied()
        .filter(|p| which(p).is_none())
        .collect();
    if !missing.is_empty() {
        return Some(format!(
            "{} not installed (apt-get install slurm-wlm munge; .ci/run does)",
            missing.join(", ")
        ));
    }
    None
}

/// A finished client command.
struct Output {
    status: ExitStatus,
    stdout: String,
    stderr: String,
}

/// Run `exe args…` in `dir` with `env`, its output in files under `logs`, killed after
/// `timeout` (then `Err`).
fn run_bounded(
    exe: &Path,
    args: &[&str],
    dir: &Path,
    env: &[(String, String)],
    logs: &Path,
    timeout: Duration,
) -> Result<Output, String> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let name = exe.file_name().unwrap_or_default().to_string_lossy();
    let out_path = logs.join(format!("cmd-{n}-{name}.out"));
    let err_path = logs.join(format!("cmd-{n}-{name}.err"));
    let what = format!("{} {}", exe.display(), args.join(" "));
    let mut child = Command::new(exe)
        .args(args)
        .current_dir(dir)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(fs::File::create(&out_path).map_err(|e| e.to_string())?)
        .stderr(fs::File::create(&err_path).map_err(|e| e.to_string())?)
        .spawn()
        .map_err(|e| format!("starting {what}: {e}"))?;
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().map_err(|e| e.to_string())? {
            break s;
        }
        if t0.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "{what} did not exit within {:.0} s",
                timeout.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Ok(Output {
        status,
        stdout: fs::read_to_string(&out_path).unwrap_or_default(),
        stderr: fs::read_to_string(&err_path).unwrap_or_default(),
    })
}

/// The last `n` lines of the file at `p` (empty if it cannot be read).
fn file_tail(p: &Path, n: usize) -> String {
    let text = fs::read_to_string(p).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// A single-node Slurm cluster in a temporary folder: munged, slurmctld and slurmd, with
/// `SLURM_CONF` pointing at its `slurm.conf`. Dropping it cancels every job, asks the
/// daemons to stop (bounded) and kills whatever did not.
struct Cluster {
    dir: PathBuf,
    env: Vec<(String, String)>,
    /// munged, slurmctld, slurmd (in start order).
    daemons: Vec<Proc>,
}

impl Cluster {
    /// Write the key and `slurm.conf` under `dir` and start the daemons, waiting (bounded)
    /// until the node is idle.
    fn start(dir: &Path) -> Self {
        let munge_dir = dir.join("munge");
        for d in [&munge_dir, &dir.join("state"), &dir.join("spool")] {
            fs::create_dir_all(d).unwrap();
        }
        // munged wants its socket's folder searchable by all, and its key readable by its
        // user only.
        fs::set_permissions(&munge_dir, fs::Permissions::from_mode(0o755)).unwrap();
        fs::set_permissions(dir, fs::Permissions::from_mode(0o755)).unwrap();
        let key = munge_dir.join("munge.key");
        let mut bytes = vec![0u8; 1024];
        {
            use std::io::Read;
            fs::File::open("/dev/urandom")
                .and_then(|mut f| f.read_exact(&mut bytes))
                .unwrap();
        }
        fs::write(&key, &bytes).unwrap();
        fs::set_permissions(&key, fs::Permissions::from_mode(0o600)).unwrap();
        let socket = munge_dir.join("munge.socket");

        let conf = dir.join("slurm.conf");
        let mut cluster = Self {
            dir: dir.to_path_buf(),
            env: vec![("SLURM_CONF".into(), conf.display().to_string())],
            daemons: Vec::new(),
        };

        // munged, in the foreground, every file of its own in the folder.
        let arg = |flag: &str, p: &Path| format!("{flag}={}", p.display());
        cluster.daemons.push(Proc::spawn(
            "munged",
            &which("munged").unwrap(),
            &[
                "--foreground".to_string(),
                arg("--key-file", &key),
                arg("--socket", &socket),
                arg("--pid-file", &munge_dir.join("munged.pid")),
                arg("--log-file", &munge_dir.join("munged.log")),
                arg("--seed-file", &munge_dir.join("munged.seed")),
            ],
            &dir.join("munged.out"),
        ));
        cluster.wait_until("munged to create its socket", |_| socket.exists());

        // The node as slurmd sees this machine (CPUs, sockets, cores, threads, memory).
        let node = cluster.run(&which("slurmd").unwrap(), &["-C"]);
        assert!(node.status.success(), "slurmd -C failed:\n{}", node.stderr);
        let node_line = node
            .stdout
            .lines()
            .find(|l| l.starts_with("NodeName="))
            .unwrap_or_else(|| panic!("slurmd -C printed no NodeName line:\n{}", node.stdout))
            .to_string();
        let node_name = node_line["NodeName=".len()..]
            .split_whitespace()
            .next()
            .unwrap()
            .to_string();
        let d = |name: &str| dir.join(name).display().to_string();
        let text = format!(
            "# A single-node cluster for tests/tests/slurm.rs: root daemons, no systemd,
# no cgroups, no accounting database.
ClusterName=murmur-test
SlurmctldHost={node_name}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={socket}
CredType=cred/munge
StateSaveLocation={state}
SlurmdSpoolDir={spool}
SlurmctldPidFile={ctld_pid}
SlurmdPidFile={slurmd_pid}
SlurmctldLogFile={ctld_log}
SlurmdLogFile={slurmd_log}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
{node_line} NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
",
            ctld_port = free_port(),
            slurmd_port = free_port(),
            socket = socket.display(),
            state = d("state"),
            spool = d("spool"),
            ctld_pid = d("slurmctld.pid"),
            slurmd_pid = d("slurmd.pid"),
            ctld_log = d("slurmctld.log"),
            slurmd_log = d("slurmd.log"),
        );
        fs::write(&conf, text).unwrap();

        cluster.spawn_daemon("slurmctld", &["-D"]);
        cluster.wait_until("slurmctld to answer scontrol ping", |c| {
            let out = c.run(&which("scontrol").unwrap(), &["ping"]);
            out.status.success() && out.stdout.contains("is UP")
        });
        cluster.spawn_daemon("slurmd", &["-D", "-N", &node_name]);
        cluster.wait_until("the node to be idle", |c| {
            let out = c.run(&which("scontrol").unwrap(), &["-o", "show", "node"]);
            out.stdout.contains("State=IDLE")
        });
        cluster
    }

    /// Start `name -f slurm.conf args…`, its output in `<name>.out`.
    fn spawn_daemon(&mut self, name: &str, args: &[&str]) {
        let conf = self.dir.join("slurm.conf").display().to_string();
        let mut all = vec!["-f".to_string(), conf];
        all.extend(args.iter().map(|a| a.to_string()));
        self.daemons.push(Proc::spawn(
            name,
            &which(name).unwrap(),
            &all,
            &self.dir.join(format!("{name}.out")),
        ));
    }

    /// Run a client command with `SLURM_CONF` set, in the cluster's folder (bounded).
    fn run(&self, exe: &Path, args: &[&str]) -> Output {
        self.run_in(exe, args, &self.dir, &[])
    }

    /// Run `exe args…` in `dir` with `SLURM_CONF` and `env` set (bounded).
    fn run_in(&self, exe: &Path, args: &[&str], dir: &Path, env: &[(String, String)]) -> Output {
        let mut all = self.env.clone();
        all.extend(env.iter().cloned());
        run_bounded(exe, args, dir, &all, &self.dir, COMMAND_TIMEOUT).unwrap_or_else(|e| {
            panic!("{e}\n{}", self.logs());
        })
    }

    /// Poll `ready` every 200 ms until it holds; panic, with the daemons' logs, when a
    /// daemon exits or after [`START_TIMEOUT`].
    fn wait_until(&mut self, what: &str, mut ready: impl FnMut(&Self) -> bool) {
        let t0 = Instant::now();
        loop {
            if ready(self) {
                return;
            }
            if let Some(st) = self.daemons.iter_mut().find_map(|d| d.try_status()) {
                panic!(
                    "a daemon exited ({st}) while waiting for {what}:\n{}",
                    self.logs()
                );
            }
            if t0.elapsed() > START_TIMEOUT {
                panic!(
                    "waited {:.0} s for {what}:\n{}",
                    START_TIMEOUT.as_secs_f64(),
                    self.logs()
                );
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Every job as `scontrol -o show job` prints it, one map of fields per job (or per
    /// pending range of array tasks).
    fn jobs(&self) -> Vec<BTreeMap<String, String>> {
        let out = self.run(&which("scontrol").unwrap(), &["-o", "show", "job"]);
        out.stdout
            .lines()
            .filter(|l| l.starts_with("JobId="))
            .map(|l| {
                l.split_whitespace()
                    .filter_map(|f| f.split_once('='))
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect()
            })
            .collect()
    }

    /// The tails of the daemons' logs.
    fn logs(&self) -> String {
        ["munged.out", "slurmctld.out", "slurmd.out"]
            .iter()
            .map(|f| format!("--- {f}:\n{}", file_tail(&self.dir.join(f), 25)))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Cancel what may still run (a failing test), so no job step outlives the daemons,
        // and ask slurmctld and slurmd to stop; then munged (no client needs it any more).
        // Every step is bounded; whatever still runs at the end is killed.
        let bounded = Duration::from_secs(10);
        let ctl_alive = self
            .daemons
            .get_mut(1)
            .is_some_and(|d| d.try_status().is_none());
        if ctl_alive {
            for (prog, args) in [("scancel", ["--user=root"]), ("scontrol", ["shutdown"])] {
                if let Some(exe) = which(prog) {
                    let _ = run_bounded(&exe, &args, &self.dir, &self.env, &self.dir, bounded);
                }
            }
        }
        let wait_for = |procs: &mut [Proc]| {
            let t0 = Instant::now();
            while t0.elapsed() < bounded && procs.iter_mut().any(|d| d.try_status().is_none()) {
                std::thread::sleep(Duration::from_millis(100));
            }
        };
        if self.daemons.len() > 1 {
            wait_for(&mut self.daemons[1..]);
        }
        // `munged --stop` signals munged and waits until its process is gone, which it
        // is only once reaped here: so it runs alongside the wait, not before it.
        let mut stopper = None;
        if let (Some(munged), Some(exe)) = (self.daemons.first_mut(), which("munged")) {
            if munged.try_status().is_none() {
                let socket = self.dir.join("munge/munge.socket");
                stopper = Command::new(exe)
                    .arg("--stop")
                    .arg(format!("--socket={}", socket.display()))
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .ok();
            }
        }
        wait_for(&mut self.daemons[..]);
        if let Some(mut c) = stopper {
            let _ = c.kill();
            let _ = c.wait();
        }
        for (name, d) in ["munged", "slurmctld", "slurmd"]
            .iter()
            .zip(self.daemons.iter_mut())
        {
            if d.try_status().is_none() {
                eprintln!(
                    "killing {name}: it did not stop within {} s",
                    bounded.as_secs()
                );
            }
            d.kill();
        }
    }
}

/// The fenced ```bash block that follows the first line of `doc` starting with `intro`.
fn bash_block(doc: &str, intro: &str) -> String {
    let mut lines = doc
        .lines()
        .skip_while(|l| !l.starts_with(intro))
        .skip_while(|l| *l != "```bash")
        .skip(1)
        .peekable();
    assert!(
        lines.peek().is_some(),
        "docs/slurm.md has no ```bash block after a line starting with {intro:?}"
    );
    let mut block = String::new();
    for l in lines.by_ref().take_while(|l| *l != "```") {
        block.push_str(l);
        block.push('\n');
    }
    block
}

/// `text` with `from` replaced by `to`; panics unless `from` occurs exactly once.
fn edit(text: &str, from: &str, to: &str, why: &str) -> String {
    let n = text.matches(from).count();
    assert_eq!(
        n, 1,
        "scaling the recipe down ({why}) expects {from:?} once in docs/slurm.md, found it {n} times"
    );
    text.replacen(from, to, 1)
}

/// The doc's `roa.sbatch`, scaled down to [`TASKS`] tasks of one CPU and [`DRAWS`] draws
/// of a 10 s horizon.
fn scaled_array_script(doc: &str) -> String {
    let s = bash_block(doc, "`roa.sbatch`");
    let s = edit(
        &s,
        "#SBATCH --array=1-50\n",
        &format!("#SBATCH --array=1-{TASKS}\n"),
        "the array's size",
    );
    // The node has the machine's cores (2 in CI): one CPU per task runs two at a time.
    let s = edit(
        &s,
        "#SBATCH --cpus-per-task=8\n",
        "#SBATCH --cpus-per-task=1\n",
        "CPUs per task",
    );
    edit(
        &s,
        "--samples 100000 --sample-seed 1 \\\n",
        &format!(
            "--samples {DRAWS} --sample-seed 1 \\\n  \
             --set time.horizon_s=10 --set time.steady_state_from_s=5 \\\n"
        ),
        "draws and horizon",
    )
}

/// The same sweep unsharded, into `$STUDY/whole`, run by `bash` outside Slurm.
fn unsharded_script(array: &str) -> String {
    let s = edit(
        array,
        "  --shard \"$SLURM_ARRAY_TASK_ID/$SHARDS\" \\\n",
        "",
        "the unsharded sweep",
    );
    edit(
        &s,
        "--out \"$STUDY/shard-$SLURM_ARRAY_TASK_ID\"",
        "--out \"$STUDY/whole\"",
        "the unsharded sweep's folder",
    )
}

/// `runs.csv`'s header and its other lines sorted (a sweep appends rows as runs finish).
fn sorted_runs(dir: &Path) -> Vec<String> {
    let text = fs::read_to_string(dir.join("runs.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[1..].sort();
    lines
}

/// True for a job state that will not change any more.
fn finished(state: &str) -> bool {
    !matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "CONFIGURING"
            | "COMPLETING"
            | "REQUEUED"
            | "RESIZING"
            | "SUSPENDED"
    )
}

#[test]
fn the_documented_job_array_and_merge_on_slurm_equal_the_unsharded_sweep() {
    let test = "the_documented_job_array_and_merge_on_slurm_equal_the_unsharded_sweep";
    if let Some(why) = skip_reason() {
        eprintln!("SKIPPED {test}: {why}");
        return;
    }
    let murmur = bin("murmur");
    let root = workspace_root();
    let doc = fs::read_to_string(root.join("docs/slurm.md")).unwrap();
    let array = scaled_array_script(&doc);
    let merge = bash_block(&doc, "`merge.sbatch`");
    let submit = bash_block(&doc, "Submit the array, then the merge");
    assert!(
        submit.contains("sbatch --parsable roa.sbatch") && submit.contains("merge.sbatch"),
        "the submit block changed:\n{submit}"
    );

    let tmp = TempDir::new("slurm");
    let t0 = Instant::now();
    let cluster = Cluster::start(&tmp.sub("cluster"));
    eprintln!(
        "single-node Slurm up in {:.1} s",
        t0.elapsed().as_secs_f64()
    );

    // The scripts in a submit folder, submitted with the doc's own commands.
    let submit_dir = tmp.sub("submit");
    let study = tmp.path().join("study");
    fs::write(submit_dir.join("roa.sbatch"), &array).unwrap();
    fs::write(submit_dir.join("merge.sbatch"), &merge).unwrap();
    fs::write(submit_dir.join("submit.sh"), &submit).unwrap();
    let env = vec![
        ("ROOT".to_string(), root.display().to_string()),
        ("MURMUR".to_string(), murmur.display().to_string()),
        ("STUDY".to_string(), study.display().to_string()),
    ];
    let bash = which("bash").unwrap();
    let t1 = Instant::now();
    let out = cluster.run_in(&bash, &["-euo", "pipefail", "submit.sh"], &submit_dir, &env);
    assert!(
        out.status.success(),
        "the doc's submit commands failed ({}):\n{}\n{}",
        out.status,
        out.stdout,
        out.stderr
    );
    // `sbatch --dependency=… merge.sbatch` prints "Submitted batch job N".
    let merge_id = out
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("Submitted batch job "))
        .unwrap_or_else(|| panic!("no merge job id in:\n{}", out.stdout))
        .trim()
        .to_string();

    // Wait for the merge job to end (it waits for every task by its dependency).
    let logs = || {
        let mut s = cluster.logs();
        for e in fs::read_dir(submit_dir.join("logs"))
            .into_iter()
            .flatten()
            .flatten()
        {
            s.push_str(&format!(
                "\n--- {}:\n{}",
                e.path().display(),
                file_tail(&e.path(), 30)
            ));
        }
        s
    };
    let jobs = loop {
        let jobs = cluster.jobs();
        let merge_job = jobs.iter().find(|j| j["JobId"] == merge_id);
        let state = merge_job.map(|j| j["JobState"].as_str()).unwrap_or("");
        let reason = merge_job.map(|j| j["Reason"].as_str()).unwrap_or("");
        if finished(state) && !state.is_empty() {
            break jobs;
        }
        if reason == "DependencyNeverSatisfied" {
            panic!(
                "a task of the array failed, so the merge never starts:\n{jobs:#?}\n{}",
                logs()
            );
        }
        if t1.elapsed() > JOBS_TIMEOUT {
            panic!(
                "the array and the merge did not end within {:.0} s:\n{jobs:#?}\n{}",
                JOBS_TIMEOUT.as_secs_f64(),
                logs()
            );
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    let on_slurm = t1.elapsed();
    let tasks: Vec<_> = jobs
        .iter()
        .filter(|j| j["JobName"] == "murmur-roa")
        .collect();
    let merge_job = jobs.iter().find(|j| j["JobId"] == merge_id).unwrap();
    assert_eq!(tasks.len(), TASKS, "one job per array task:\n{jobs:#?}");
    for j in tasks.iter().copied().chain([merge_job]) {
        assert_eq!(
            (j["JobState"].as_str(), j["ExitCode"].as_str()),
            ("COMPLETED", "0:0"),
            "job {} ({}):\n{}",
            j["JobId"],
            j["JobName"],
            logs()
        );
    }
    let mut task_ids: Vec<usize> = tasks
        .iter()
        .map(|j| j["ArrayTaskId"].parse().unwrap())
        .collect();
    task_ids.sort();
    assert_eq!(task_ids, (1..=TASKS).collect::<Vec<_>>());
    // The merge started only after the last task ended.
    let last_task_end = tasks.iter().map(|j| j["EndTime"].clone()).max().unwrap();
    assert!(
        merge_job["StartTime"] >= last_task_end,
        "the merge started at {} before the last task ended at {last_task_end}",
        merge_job["StartTime"]
    );
    eprintln!(
        "array of {TASKS} and merge done on Slurm in {:.1} s",
        on_slurm.as_secs_f64()
    );

    // Each task wrote its own shard folder; the merge wrote the merged sweep and its plot.
    for k in 1..=TASKS {
        let shard = fs::read_to_string(study.join(format!("shard-{k}/sweep.toml"))).unwrap();
        assert!(
            shard.contains(&format!("{k}/{TASKS}")),
            "shard-{k}/sweep.toml does not record shard {k}/{TASKS}"
        );
    }
    let merged = study.join("merged");
    assert!(
        merged.join("figures/scatter_success.png").is_file(),
        "the merge job's `murmur plot` wrote no figure:\n{}",
        logs()
    );

    // The same sweep, unsharded, outside Slurm.
    fs::write(submit_dir.join("whole.sh"), unsharded_script(&array)).unwrap();
    let whole_env = [
        env.clone(),
        vec![
            ("SLURM_ARRAY_TASK_COUNT".to_string(), "1".to_string()),
            ("SLURM_CPUS_PER_TASK".to_string(), "2".to_string()),
        ],
    ]
    .concat();
    let out = run_bounded(
        &bash,
        &["whole.sh"],
        &submit_dir,
        &whole_env,
        tmp.path(),
        COMMAND_TIMEOUT,
    )
    .unwrap();
    assert!(
        out.status.success(),
        "the unsharded sweep failed ({}):\n{}\n{}",
        out.status,
        out.stdout,
        out.stderr
    );
    let whole = study.join("whole");
    let merged_grid = fs::read(merged.join("grid.csv")).unwrap();
    let whole_grid = fs::read(whole.join("grid.csv")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&merged_grid),
        String::from_utf8_lossy(&whole_grid),
        "the merged grid.csv differs from the unsharded sweep's"
    );
    assert_eq!(
        merged_grid.iter().filter(|b| **b == b'\n').count(),
        1 + DRAWS,
        "header + one row per draw"
    );
    assert_eq!(sorted_runs(&merged), sorted_runs(&whole), "runs.csv rows");
    let t2 = Instant::now();
    drop(cluster);
    eprintln!(
        "daemons stopped in {:.1} s; whole test {:.1} s",
        t2.elapsed().as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
}
