//! `murmur run --secure`: authentication and access control for a run, with credentials
//! made for it.
//!
//! [`generate`] writes into a folder (mode 0700, files 0600) a random password for the
//! controller, the plant's dictionary of accepted users (`plant.credentials`), and one
//! Zenoh configuration per node ([`plant_config`], [`controller_config`]), which the
//! launcher hands to the nodes with `--zenoh-config`. They are the configurations of
//! `docs/secure/` (a test checks that both give the same policy), with fresh secrets:
//!
//! - Zenoh's user/password authentication: the controller proves its password to the
//!   plant when it connects (an HMAC of a nonce; the password never crosses the
//!   network); a session without it cannot connect to the plant at all.
//! - Access control, default deny: only the `controller` user may put on
//!   `murmur/*/link/actuator` and `murmur/*/sync/to_plant`, and only it receives the
//!   plant's puts; the controller accepts puts on `murmur/*/link/sensor` and
//!   `murmur/*/sync/to_controller` only from the plant (by its Zenoh id: Zenoh's
//!   password check authenticates only the side that connects). Subscriber declarations
//!   and the liveliness tokens of the two nodes are allowed on the same keys.
//! - No gossip and no multicast scouting: each node talks only to the endpoints it is
//!   given.
//!
//! The password is never printed. It does not affect results, so it comes from the
//! operating system's generator, not from the scenario's seed.

use rand::distr::Alphanumeric;
use rand::Rng;
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The controller's user name.
pub const CONTROLLER_USER: &str = "controller";

/// The files [`generate`] wrote.
#[derive(Debug, Clone)]
pub struct SecureFiles {
    /// The plant's `--zenoh-config`.
    pub plant_config: PathBuf,
    /// The controller's `--zenoh-config`.
    pub controller_config: PathBuf,
    /// The plant's dictionary of accepted users.
    pub credentials: PathBuf,
}

/// The key expressions each node puts on.
fn keys_of(role: &str) -> Vec<&'static str> {
    match role {
        "plant" => vec!["murmur/*/link/sensor", "murmur/*/sync/to_controller"],
        _ => vec!["murmur/*/link/actuator", "murmur/*/sync/to_plant"],
    }
}

/// The access-control policy of node `me` towards its peer, the subject `peer`
/// (matched as `subject`): the peer's puts and subscriptions in, ours out, both
/// liveliness tokens, nothing else.
pub fn access_control(me: &str, peer: &str, subject: Value) -> Value {
    let alive = ["murmur/*/alive/plant", "murmur/*/alive/controller"];
    let rules = json!([
        { "id": format!("{peer}-puts"), "messages": ["put"], "flows": ["ingress"],
          "permission": "allow", "key_exprs": keys_of(peer) },
        { "id": format!("{me}-puts"), "messages": ["put"], "flows": ["egress"],
          "permission": "allow", "key_exprs": keys_of(me) },
        { "id": format!("{peer}-subscribes"), "messages": ["declare_subscriber"],
          "flows": ["ingress"], "permission": "allow", "key_exprs": keys_of(me) },
        { "id": format!("{me}-subscribes"), "messages": ["declare_subscriber"],
          "flows": ["egress"], "permission": "allow", "key_exprs": keys_of(peer) },
        { "id": "liveliness",
          "messages": ["liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
          "flows": ["ingress", "egress"], "permission": "allow", "key_exprs": alive },
    ]);
    let ids: Vec<Value> = rules
        .as_array()
        .map(|r| r.iter().map(|x| x["id"].clone()).collect())
        .unwrap_or_default();
    let mut subj = subject;
    subj["id"] = json!(peer);
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [subj],
        "policies": [{ "rules": ids, "subjects": [peer] }],
    })
}

/// The plant's Zenoh configuration: its Zenoh id `plant_zid` (the controller names it
/// by that), the dictionary of users it accepts, and its policy.
pub fn plant_config(plant_zid: &str, dictionary: &Path) -> Value {
    json!({
        "id": plant_zid,
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": { "auth": { "usrpwd": { "dictionary_file": dictionary.display().to_string() } } },
        "access_control": access_control("plant", "controller", json!({ "usernames": [CONTROLLER_USER] })),
    })
}

/// The controller's Zenoh configuration: its credentials and its policy (the plant is
/// the node with id `plant_zid`).
pub fn controller_config(password: &str, plant_zid: &str) -> Value {
    json!({
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": { "auth": { "usrpwd": { "user": CONTROLLER_USER, "password": password } } },
        "access_control": access_control("controller", "plant", json!({ "zids": [plant_zid] })),
    })
}

/// `n` random alphanumeric characters from the operating system's generator.
pub fn random_password(n: usize) -> String {
    rand::rng()
        .sample_iter(&Alphanumeric)
        .take(n)
        .map(char::from)
        .collect()
}

/// A random Zenoh id: 32 hexadecimal digits, the first non-zero.
pub fn random_zid() -> String {
    let mut rng = rand::rng();
    let first = rng.random_range(1..16u8);
    let mut s = format!("{first:x}");
    for _ in 0..31 {
        s.push_str(&format!("{:x}", rng.random_range(0..16u8)));
    }
    s
}

fn private_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create(true).truncate(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut o, 0o600);
    let mut f = o.open(path)?;
    f.write_all(bytes)?;
    f.flush()
}

/// Writes fresh credentials and both nodes' configurations into `dir` (created, mode
/// 0700).
pub fn generate(dir: &Path) -> anyhow::Result<SecureFiles> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .with_context(|| format!("making {} private", dir.display()))?;
    }
    let dir = std::fs::canonicalize(dir).with_context(|| format!("resolving {}", dir.display()))?;
    let password = random_password(32);
    let zid = random_zid();
    let files = SecureFiles {
        plant_config: dir.join("plant.json5"),
        controller_config: dir.join("controller.json5"),
        credentials: dir.join("plant.credentials"),
    };
    let write = |path: &Path, text: String| {
        private_file(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
    };
    write(
        &files.credentials,
        format!("{CONTROLLER_USER}:{password}\n"),
    )?;
    write(
        &files.plant_config,
        serde_json::to_string_pretty(&plant_config(&zid, &files.credentials))?,
    )?;
    write(
        &files.controller_config,
        serde_json::to_string_pretty(&controller_config(&password, &zid))?,
    )?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_files_are_private_fresh_and_consistent() {
        let dir = std::env::temp_dir().join(format!("murmur-secure-{}", std::process::id()));
        let a = generate(&dir).unwrap();
        let cred = std::fs::read_to_string(&a.credentials).unwrap();
        let (user, pw) = cred.trim().split_once(':').unwrap();
        assert_eq!(user, "controller");
        assert_eq!(pw.len(), 32);
        let ctl: Value =
            serde_json::from_str(&std::fs::read_to_string(&a.controller_config).unwrap()).unwrap();
        assert_eq!(ctl["transport"]["auth"]["usrpwd"]["password"], pw);
        let plant: Value =
            serde_json::from_str(&std::fs::read_to_string(&a.plant_config).unwrap()).unwrap();
        assert_eq!(
            ctl["access_control"]["subjects"][0]["zids"][0], plant["id"],
            "the controller names the plant by its id"
        );
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            for f in [&a.credentials, &a.plant_config, &a.controller_config] {
                let mode = std::fs::metadata(f).unwrap().permissions().mode() & 0o777;
                assert_eq!(mode, 0o600, "{}", f.display());
            }
        }
        let b = generate(&dir.join("again")).unwrap();
        assert_ne!(
            std::fs::read_to_string(&b.credentials).unwrap(),
            cred,
            "fresh credentials each time"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
