//! An authenticated off-board link: Zenoh over mutual TLS, and the router's access control
//! deciding who may write which key of a mission (docs/security.md).
//!
//! Every session of a secure swarm is a client of one router (`scoutflow swarm`), so every
//! message crosses the router, which checks each one against the rules of [`AccessPolicy`]:
//! the ground station alone writes the mission commands and the plans, vehicle `i` alone
//! writes `uav/<i>/{status,map,delta,claim,pose}` (and declares `uav/<i>/alive`, answers
//! `uav/<i>/swarm-map`); everyone with a certificate of the mission's CA and a known common
//! name reads the mission's keys. Who is who comes from the common name (CN) of the
//! certificate the client showed in the TLS handshake ([`LinkRole::common_name`]); a client
//! without a certificate of the CA never gets past the handshake.
//!
//! [`SecureLink`] turns paths and a role into the Zenoh configuration
//! ([`SecureLink::json5`], [`SecureLink::config`]) and opens the session
//! ([`SecureLink::open`]), refusing missing, unreadable or non-PEM files and any endpoint or
//! mode that would go around the router.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use zenoh::{Config, Session, Wait};

use crate::offboard::{MissionKeys, ZenohMode, ZenohOptions};
use crate::onboard::OnboardError;

/// The common name of the ground station's certificate.
pub const GROUND_CN: &str = "ground";
/// The common name of an observer's certificate (the swarm's simulator, a monitor).
pub const OBSERVER_CN: &str = "observer";
/// The common name of the router's certificate (its subject alternative names must also hold
/// the host name or address the clients connect to).
pub const ROUTER_CN: &str = "router";
/// The largest certificate or key file read, bytes (a PEM chain is a few KiB).
pub const MAX_PEM_BYTES: u64 = 1 << 20;

/// The common name of vehicle `id`'s certificate: `uav<id>`.
pub fn vehicle_cn(id: u32) -> String {
    format!("uav{id}")
}

/// Why an authenticated link could not be configured or opened.
#[derive(Debug, thiserror::Error)]
pub enum SecureLinkError {
    /// A certificate or key file does not exist.
    #[error("{what} {path:?} does not exist (docs/security.md shows how to make it)")]
    Missing {
        /// Which file (`CA certificate`, `certificate`, `private key`).
        what: &'static str,
        /// Its path.
        path: PathBuf,
    },
    /// A certificate or key file exists but cannot be read.
    #[error("{what} {path:?} cannot be read: {source}")]
    Unreadable {
        /// Which file.
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// A file far larger than any certificate or key.
    #[error("{what} {path:?} holds {bytes} bytes, more than a PEM file of {MAX_PEM_BYTES}")]
    TooLarge {
        /// Which file.
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// Its size.
        bytes: u64,
    },
    /// A file without the PEM block it should hold.
    #[error("{what} {path:?} is not PEM: it holds no `-----BEGIN {expected}-----` block")]
    NotPem {
        /// Which file.
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// The block expected (`CERTIFICATE`, `PRIVATE KEY`).
        expected: &'static str,
    },
    /// A private key protected by a passphrase: Zenoh cannot read it.
    #[error(
        "private key {0:?} is encrypted; Zenoh reads only unencrypted keys (protect it by file \
         permissions, `openssl pkcs8 -topk8 -nocrypt` removes the passphrase)"
    )]
    EncryptedKey(PathBuf),
    /// A path that is not UTF-8 (Zenoh's configuration holds strings).
    #[error("path {0:?} is not UTF-8")]
    NonUtf8Path(PathBuf),
    /// An endpoint that is not QUIC (TLS 1.3 inside). Zenoh 1.10's `tls/` (TLS over TCP)
    /// link is refused: it reads and writes one rustls connection from two tasks without a
    /// lock and crashes the process under load (eclipse-zenoh/zenoh#2557; we saw it as a
    /// SIGILL in `rustls::conn::check_error` on the router).
    #[error(
        "endpoint {0:?} is not QUIC: the authenticated link takes only `quic/HOST:PORT` \
         (mutual TLS 1.3 over UDP; Zenoh 1.10's `tls/` link is unsound under load, \
         eclipse-zenoh/zenoh#2557, docs/security.md)"
    )]
    NotQuic(String),
    /// A session mode that does not fit the role.
    #[error("the {role} must be a Zenoh {expected}, not a {found}")]
    WrongMode {
        /// The role's certificate name.
        role: String,
        /// The mode the role needs.
        expected: &'static str,
        /// The mode given.
        found: &'static str,
    },
    /// A client that listens: others could reach it around the router's access control.
    #[error(
        "the {role} must not listen (it would take sessions around the router's access \
         control); remove {endpoints:?}"
    )]
    ClientListens {
        /// The role's certificate name.
        role: String,
        /// The listen endpoints given.
        endpoints: Vec<String>,
    },
    /// A router with nothing to listen on.
    #[error("the router needs a `quic/HOST:PORT` endpoint to listen on")]
    NoListen,
    /// A client with no router to connect to.
    #[error("the {0} needs the router's `quic/HOST:PORT` endpoint to connect to")]
    NoConnect(String),
    /// Multicast scouting asked for: it would find endpoints outside the router.
    #[error("multicast scouting must be off on the authenticated link (connect to the router)")]
    Scouting,
    /// A swarm policy of no vehicle.
    #[error("an access policy needs at least one vehicle")]
    NoVehicles,
    /// An invalid mission name.
    #[error(transparent)]
    Mission(#[from] OnboardError),
    /// Zenoh refused the configuration.
    #[error("zenoh refused the authenticated link's configuration: {0}")]
    Config(zenoh::Error),
    /// The session could not be opened (for a client: the router refused its certificate, the
    /// router's certificate did not verify, or the router is not there).
    #[error("could not open the authenticated Zenoh session: {0}")]
    Open(zenoh::Error),
}

/// Who may write what on one mission: the router's access control.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AccessPolicy {
    mission: String,
    keys: MissionKeys,
    vehicles: u32,
}

/// What a process is on the authenticated link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkRole {
    /// The router every other session connects to; it enforces the policy.
    Router(AccessPolicy),
    /// The ground station: writes the mission commands and plans, answers `swarm/map` and
    /// `state`.
    GroundStation,
    /// Vehicle `id`: writes its own status, map, deltas, claims and poses.
    Vehicle(u32),
    /// Reads the mission and writes nothing (the swarm's simulator, a monitor).
    Observer,
}

impl LinkRole {
    /// The common name its certificate carries: [`ROUTER_CN`], [`GROUND_CN`],
    /// [`vehicle_cn`] or [`OBSERVER_CN`].
    pub fn common_name(&self) -> String {
        match self {
            LinkRole::Router(_) => ROUTER_CN.to_string(),
            LinkRole::GroundStation => GROUND_CN.to_string(),
            LinkRole::Vehicle(id) => vehicle_cn(*id),
            LinkRole::Observer => OBSERVER_CN.to_string(),
        }
    }

    /// The Zenoh mode the role runs as: the router, or a client of it.
    pub fn mode(&self) -> ZenohMode {
        match self {
            LinkRole::Router(_) => ZenohMode::Router,
            _ => ZenohMode::Client,
        }
    }
}

fn mode_name(mode: ZenohMode) -> &'static str {
    match mode {
        ZenohMode::Peer => "peer",
        ZenohMode::Client => "client",
        ZenohMode::Router => "router",
    }
}

/// A JSON string literal of `s`.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if u32::from(c) < 0x20 || c == '\u{7f}' => {
                let _ = write!(out, "\\u{:04x}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn list<S: AsRef<str>>(items: &[S]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| quote(s.as_ref())).collect();
    format!("[{}]", quoted.join(", "))
}

/// One ACL rule: `id` allows `messages` on `keys` in `flow`.
fn rule(out: &mut String, id: &str, flow: &str, messages: &[&str], keys: &[String]) {
    let _ = writeln!(
        out,
        "      {{ id: {}, permission: \"allow\", flows: [{}], messages: {}, key_exprs: {} }},",
        quote(id),
        quote(flow),
        list(messages),
        list(keys)
    );
}

/// Everything a known subject may receive from the router (egress).
const READ: &[&str] = &[
    "put",
    "declare_subscriber",
    "declare_queryable",
    "query",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];
/// Everything a known subject may ask of the router (ingress): subscribe, query, watch.
const LISTEN: &[&str] = &[
    "declare_subscriber",
    "query",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

impl AccessPolicy {
    /// The policy of mission `mission` (1-32 characters of `[A-Za-z0-9_-]`) for a swarm of
    /// vehicles `0..vehicles`.
    pub fn new(mission: &str, vehicles: u32) -> Result<Self, SecureLinkError> {
        let keys = MissionKeys::new(mission)?;
        if vehicles == 0 {
            return Err(SecureLinkError::NoVehicles);
        }
        Ok(Self {
            mission: mission.to_string(),
            keys,
            vehicles,
        })
    }

    /// The mission.
    pub fn mission(&self) -> &str {
        &self.mission
    }

    /// Vehicles in the swarm (ids `0..vehicles`).
    pub fn vehicles(&self) -> u32 {
        self.vehicles
    }

    /// The `access_control` object of the router's Zenoh configuration (JSON5). Everything not
    /// allowed here is denied: messages of unknown subjects, keys outside the mission, writes
    /// to another's keys, deletes.
    pub fn json5(&self) -> String {
        let keys = &self.keys;
        let all = vec![format!("scoutflow/{}/**", self.mission)];
        let mut out = String::from("{\n    enabled: true,\n    default_permission: \"deny\",\n");
        out.push_str("    rules: [\n");
        rule(&mut out, "read", "egress", READ, &all);
        rule(&mut out, "listen", "ingress", LISTEN, &all);
        rule(
            &mut out,
            "ground-put",
            "ingress",
            &["put"],
            &[keys.command(), keys.every_vehicle("plan")],
        );
        rule(
            &mut out,
            "ground-answer",
            "ingress",
            &["declare_queryable", "reply"],
            &[keys.swarm_map(), keys.state()],
        );
        for v in 0..self.vehicles {
            let cn = vehicle_cn(v);
            rule(
                &mut out,
                &format!("{cn}-put"),
                "ingress",
                &["put"],
                &[
                    keys.status(v),
                    keys.map(v),
                    keys.swarm_delta(v),
                    keys.swarm_claim(v),
                    keys.swarm_pose(v),
                ],
            );
            rule(
                &mut out,
                &format!("{cn}-alive"),
                "ingress",
                &["liveliness_token"],
                &[keys.alive(v)],
            );
            rule(
                &mut out,
                &format!("{cn}-answer"),
                "ingress",
                &["declare_queryable", "reply"],
                &[keys.vehicle_map(v)],
            );
        }
        out.push_str("    ],\n    subjects: [\n");
        let mut members = vec![GROUND_CN.to_string(), OBSERVER_CN.to_string()];
        members.extend((0..self.vehicles).map(vehicle_cn));
        let _ = writeln!(
            out,
            "      {{ id: \"members\", cert_common_names: {} }},",
            list(&members)
        );
        for cn in std::iter::once(GROUND_CN.to_string()).chain((0..self.vehicles).map(vehicle_cn)) {
            let _ = writeln!(
                out,
                "      {{ id: {}, cert_common_names: [{}] }},",
                quote(&cn),
                quote(&cn)
            );
        }
        out.push_str("    ],\n    policies: [\n");
        out.push_str(
            "      { id: \"members read and listen\", subjects: [\"members\"], rules: [\"read\", \"listen\"] },\n",
        );
        out.push_str(
            "      { id: \"ground writes\", subjects: [\"ground\"], rules: [\"ground-put\", \"ground-answer\"] },\n",
        );
        for v in 0..self.vehicles {
            let cn = vehicle_cn(v);
            let _ = writeln!(
                out,
                "      {{ id: {}, subjects: [{}], rules: [{}, {}, {}] }},",
                quote(&format!("{cn} writes")),
                quote(&cn),
                quote(&format!("{cn}-put")),
                quote(&format!("{cn}-alive")),
                quote(&format!("{cn}-answer"))
            );
        }
        out.push_str("    ],\n  }");
        out
    }
}

/// The files and role of one process on the authenticated link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecureLink {
    /// The mission's CA certificate (PEM): the router trusts client certificates it signed,
    /// the clients trust the router's certificate it signed.
    pub ca_certificate: PathBuf,
    /// This process's certificate (PEM), signed by the CA, its CN the role's
    /// ([`LinkRole::common_name`]).
    pub certificate: PathBuf,
    /// This process's private key (PEM, PKCS#8, SEC1 or PKCS#1, unencrypted).
    pub private_key: PathBuf,
    /// What this process is.
    pub role: LinkRole,
}

/// Reads `path` (at most [`MAX_PEM_BYTES`]) and checks it holds a `-----BEGIN <label>` block.
fn check_pem(what: &'static str, path: &Path, label: &'static str) -> Result<(), SecureLinkError> {
    let meta = std::fs::metadata(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => SecureLinkError::Missing {
            what,
            path: path.to_path_buf(),
        },
        _ => SecureLinkError::Unreadable {
            what,
            path: path.to_path_buf(),
            source,
        },
    })?;
    if meta.len() > MAX_PEM_BYTES {
        return Err(SecureLinkError::TooLarge {
            what,
            path: path.to_path_buf(),
            bytes: meta.len(),
        });
    }
    let bytes = std::fs::read(path).map_err(|source| SecureLinkError::Unreadable {
        what,
        path: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8_lossy(&bytes);
    if text.contains("-----BEGIN ENCRYPTED PRIVATE KEY-----")
        || text.contains("Proc-Type: 4,ENCRYPTED")
    {
        return Err(SecureLinkError::EncryptedKey(path.to_path_buf()));
    }
    let found = text.lines().any(|l| {
        let l = l.trim();
        l.starts_with("-----BEGIN ") && l.ends_with(&format!("{label}-----"))
    });
    if !found {
        return Err(SecureLinkError::NotPem {
            what,
            path: path.to_path_buf(),
            expected: label,
        });
    }
    Ok(())
}

#[cfg(unix)]
fn warn_if_key_readable_by_others(path: &Path) {
    use std::os::unix::fs::PermissionsExt;
    if let Ok(meta) = std::fs::metadata(path)
        && meta.permissions().mode() & 0o077 != 0
    {
        tracing::warn!(
            "private key {path:?} can be read by other users (mode {:o}); `chmod 600` it",
            meta.permissions().mode() & 0o777
        );
    }
}

#[cfg(not(unix))]
fn warn_if_key_readable_by_others(_path: &Path) {}

fn utf8(path: &Path) -> Result<&str, SecureLinkError> {
    path.to_str()
        .ok_or_else(|| SecureLinkError::NonUtf8Path(path.to_path_buf()))
}

impl SecureLink {
    /// A link of `role` with these files.
    pub fn new(
        role: LinkRole,
        ca_certificate: impl Into<PathBuf>,
        certificate: impl Into<PathBuf>,
        private_key: impl Into<PathBuf>,
    ) -> Self {
        Self {
            ca_certificate: ca_certificate.into(),
            certificate: certificate.into(),
            private_key: private_key.into(),
            role,
        }
    }

    /// A link of `role` with the files of `dir` named as docs/security.md makes them:
    /// `ca.pem`, `<cn>.pem` and `<cn>.key`, where `<cn>` is the role's common name
    /// (`router`, `ground`, `uav3`, `observer`).
    pub fn in_dir(dir: &Path, role: LinkRole) -> Self {
        let cn = role.common_name();
        Self::new(
            role,
            dir.join("ca.pem"),
            dir.join(format!("{cn}.pem")),
            dir.join(format!("{cn}.key")),
        )
    }

    /// Checks that the three files exist, can be read and hold PEM blocks of the right kind
    /// (the certificate files a `CERTIFICATE`, the key an unencrypted `PRIVATE KEY`). Warns
    /// when the key can be read by other users.
    pub fn check_files(&self) -> Result<(), SecureLinkError> {
        check_pem("CA certificate", &self.ca_certificate, "CERTIFICATE")?;
        check_pem("certificate", &self.certificate, "CERTIFICATE")?;
        check_pem("private key", &self.private_key, "PRIVATE KEY")?;
        warn_if_key_readable_by_others(&self.private_key);
        Ok(())
    }

    fn check_options(&self, options: &ZenohOptions) -> Result<(), SecureLinkError> {
        let role = self.role.common_name();
        let expected = self.role.mode();
        if options.mode != expected {
            return Err(SecureLinkError::WrongMode {
                role,
                expected: mode_name(expected),
                found: mode_name(options.mode),
            });
        }
        if let Some(e) = options
            .listen
            .iter()
            .chain(&options.connect)
            .find(|e| !e.starts_with("quic/"))
        {
            return Err(SecureLinkError::NotQuic(e.clone()));
        }
        if options.multicast_scouting {
            return Err(SecureLinkError::Scouting);
        }
        match self.role {
            LinkRole::Router(_) if options.listen.is_empty() => Err(SecureLinkError::NoListen),
            LinkRole::Router(_) => Ok(()),
            _ if !options.listen.is_empty() => Err(SecureLinkError::ClientListens {
                role,
                endpoints: options.listen.clone(),
            }),
            _ if options.connect.is_empty() => Err(SecureLinkError::NoConnect(role)),
            _ => Ok(()),
        }
    }

    /// The Zenoh configuration (JSON5) of this link with `options`' endpoints and lease: TLS
    /// with client certificates required and the server's name verified, multicast scouting
    /// and gossip off, and for the router its access control. Refuses a mode that does not
    /// fit the role ([`LinkRole::mode`]), an endpoint that is not `quic/`, a client that
    /// listens, and multicast scouting. Does not read the files ([`Self::config`] does).
    pub fn json5(&self, options: &ZenohOptions) -> Result<String, SecureLinkError> {
        self.check_options(options)?;
        let ca = quote(utf8(&self.ca_certificate)?);
        let cert = quote(utf8(&self.certificate)?);
        let key = quote(utf8(&self.private_key)?);
        let (side, acl) = match &self.role {
            LinkRole::Router(policy) => ("listen", Some(policy.json5())),
            _ => ("connect", None),
        };
        let mut out = String::from("{\n");
        let _ = writeln!(out, "  mode: {},", quote(mode_name(options.mode)));
        let _ = writeln!(out, "  listen: {{ endpoints: {} }},", list(&options.listen));
        let _ = writeln!(
            out,
            "  connect: {{ endpoints: {} }},",
            list(&options.connect)
        );
        out.push_str(
            "  scouting: { multicast: { enabled: false }, gossip: { enabled: false } },\n",
        );
        out.push_str("  transport: {\n    link: {\n");
        if let Some(ms) = options.lease_ms {
            let _ = writeln!(out, "      tx: {{ lease: {ms} }},");
        }
        out.push_str("      tls: {\n");
        let _ = writeln!(out, "        root_ca_certificate: {ca},");
        let _ = writeln!(out, "        {side}_certificate: {cert},");
        let _ = writeln!(out, "        {side}_private_key: {key},");
        out.push_str("        enable_mtls: true,\n");
        out.push_str("        verify_name_on_connect: true,\n");
        out.push_str("        close_link_on_expiration: true,\n");
        out.push_str("      },\n    },\n  },\n");
        if let Some(acl) = acl {
            let _ = writeln!(out, "  access_control: {acl},");
        }
        out.push_str("}\n");
        Ok(out)
    }

    /// The Zenoh configuration of this link: [`Self::check_files`], then [`Self::json5`].
    pub fn config(&self, options: &ZenohOptions) -> Result<Config, SecureLinkError> {
        self.check_files()?;
        let text = self.json5(options)?;
        Config::from_json5(&text).map_err(SecureLinkError::Config)
    }

    /// Opens the session of this link. A client's open fails when the router refuses its
    /// certificate or its certificate's CA, when the router's certificate does not verify
    /// against the CA or name the host connected to, or when no router answers.
    pub fn open(&self, options: &ZenohOptions) -> Result<Session, SecureLinkError> {
        let config = self.config(options)?;
        zenoh::open(config).wait().map_err(SecureLinkError::Open)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn client(connect: &str) -> ZenohOptions {
        ZenohOptions {
            mode: ZenohMode::Client,
            connect: vec![connect.to_string()],
            ..ZenohOptions::default()
        }
    }

    fn router(listen: &str) -> ZenohOptions {
        ZenohOptions {
            mode: ZenohMode::Router,
            listen: vec![listen.to_string()],
            ..ZenohOptions::default()
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "scoutflow-secure-unit-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    const CERT: &str = "-----BEGIN CERTIFICATE-----\nMIIB\n-----END CERTIFICATE-----\n";
    const KEY: &str = "-----BEGIN PRIVATE KEY-----\nMIIB\n-----END PRIVATE KEY-----\n";

    #[test]
    fn common_names_follow_the_roles() {
        assert_eq!(LinkRole::Vehicle(3).common_name(), "uav3");
        assert_eq!(LinkRole::GroundStation.common_name(), "ground");
        assert_eq!(LinkRole::Observer.common_name(), "observer");
        let p = AccessPolicy::new("m", 2).unwrap();
        assert_eq!(LinkRole::Router(p).common_name(), "router");
        let link = SecureLink::in_dir(Path::new("/pki"), LinkRole::Vehicle(7));
        assert_eq!(link.certificate, Path::new("/pki/uav7.pem"));
        assert_eq!(link.private_key, Path::new("/pki/uav7.key"));
        assert_eq!(link.ca_certificate, Path::new("/pki/ca.pem"));
    }

    #[test]
    fn options_that_go_around_the_router_are_refused() {
        let v = SecureLink::in_dir(Path::new("/pki"), LinkRole::Vehicle(0));
        let e = v.json5(&client("tcp/127.0.0.1:7447")).unwrap_err();
        assert!(
            matches!(e, SecureLinkError::NotQuic(ref s) if s == "tcp/127.0.0.1:7447"),
            "{e}"
        );
        // TLS over TCP is refused too, naming the upstream bug that rules it out.
        let e = v.json5(&client("tls/127.0.0.1:7447")).unwrap_err();
        assert!(
            matches!(e, SecureLinkError::NotQuic(_)) && e.to_string().contains("zenoh#2557"),
            "{e}"
        );
        let mut peer = client("quic/127.0.0.1:7447");
        peer.mode = ZenohMode::Peer;
        let e = v.json5(&peer).unwrap_err();
        assert!(matches!(e, SecureLinkError::WrongMode { .. }), "{e}");
        assert!(
            e.to_string().contains("must be a Zenoh client, not a peer"),
            "{e}"
        );
        let mut listens = client("quic/127.0.0.1:7447");
        listens.listen = vec!["quic/0.0.0.0:7448".into()];
        assert!(matches!(
            v.json5(&listens).unwrap_err(),
            SecureLinkError::ClientListens { .. }
        ));
        let mut scouting = client("quic/127.0.0.1:7447");
        scouting.multicast_scouting = true;
        assert!(matches!(
            v.json5(&scouting).unwrap_err(),
            SecureLinkError::Scouting
        ));
        let none = ZenohOptions {
            mode: ZenohMode::Client,
            ..ZenohOptions::default()
        };
        assert!(matches!(
            v.json5(&none).unwrap_err(),
            SecureLinkError::NoConnect(_)
        ));
        let r = SecureLink::in_dir(
            Path::new("/pki"),
            LinkRole::Router(AccessPolicy::new("m", 1).unwrap()),
        );
        let no_listen = ZenohOptions {
            mode: ZenohMode::Router,
            ..ZenohOptions::default()
        };
        assert!(matches!(
            r.json5(&no_listen).unwrap_err(),
            SecureLinkError::NoListen
        ));
        assert!(r.json5(&router("quic/0.0.0.0:7447")).is_ok());
    }

    #[test]
    fn bad_policies_are_refused() {
        assert!(matches!(
            AccessPolicy::new("m", 0).unwrap_err(),
            SecureLinkError::NoVehicles
        ));
        assert!(matches!(
            AccessPolicy::new("no/slash", 1).unwrap_err(),
            SecureLinkError::Mission(_)
        ));
    }

    #[test]
    fn missing_unreadable_and_non_pem_files_are_named() {
        let dir = scratch("files");
        let link = SecureLink::in_dir(&dir, LinkRole::GroundStation);
        let opts = client("quic/127.0.0.1:7447");
        let e = link.config(&opts).unwrap_err();
        assert!(
            matches!(
                e,
                SecureLinkError::Missing {
                    what: "CA certificate",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("ca.pem"), "{e}");
        std::fs::write(dir.join("ca.pem"), CERT).unwrap();
        std::fs::write(dir.join("ground.pem"), "not a certificate").unwrap();
        let e = link.config(&opts).unwrap_err();
        assert!(
            matches!(
                e,
                SecureLinkError::NotPem {
                    what: "certificate",
                    expected: "CERTIFICATE",
                    ..
                }
            ),
            "{e}"
        );
        std::fs::write(dir.join("ground.pem"), CERT).unwrap();
        // A directory where the key should be cannot be read as a file.
        std::fs::create_dir_all(dir.join("ground.key")).unwrap();
        let e = link.config(&opts).unwrap_err();
        assert!(
            matches!(
                e,
                SecureLinkError::Unreadable {
                    what: "private key",
                    ..
                }
            ),
            "{e}"
        );
        std::fs::remove_dir(dir.join("ground.key")).unwrap();
        std::fs::write(
            dir.join("ground.key"),
            "-----BEGIN ENCRYPTED PRIVATE KEY-----\nMIIB\n-----END ENCRYPTED PRIVATE KEY-----\n",
        )
        .unwrap();
        assert!(matches!(
            link.config(&opts).unwrap_err(),
            SecureLinkError::EncryptedKey(_)
        ));
        // A certificate where the key should be.
        std::fs::write(dir.join("ground.key"), CERT).unwrap();
        assert!(matches!(
            link.config(&opts).unwrap_err(),
            SecureLinkError::NotPem {
                expected: "PRIVATE KEY",
                ..
            }
        ));
        std::fs::write(dir.join("ground.key"), KEY).unwrap();
        link.check_files().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_router_config_holds_tls_and_the_policy() {
        let r = SecureLink::in_dir(
            Path::new("/pki"),
            LinkRole::Router(AccessPolicy::new("m1", 2).unwrap()),
        );
        let mut opts = router("quic/0.0.0.0:7447");
        opts.lease_ms = Some(1500);
        let text = r.json5(&opts).unwrap();
        // Zenoh takes it.
        let config = Config::from_json5(&text).unwrap();
        assert_eq!(
            config.get_json("transport/link/tls/enable_mtls").unwrap(),
            "true"
        );
        assert_eq!(
            config
                .get_json("transport/link/tls/listen_certificate")
                .unwrap(),
            "\"/pki/router.pem\""
        );
        assert_eq!(config.get_json("transport/link/tx/lease").unwrap(), "1500");
        let acl = config.get_json("access_control").unwrap();
        assert!(acl.contains("\"default_permission\":\"deny\""), "{acl}");
        for key in [
            "scoutflow/m1/command",
            "scoutflow/m1/uav/*/plan",
            "scoutflow/m1/uav/1/delta",
            "scoutflow/m1/uav/0/alive",
            "scoutflow/m1/uav/1/swarm-map",
        ] {
            assert!(acl.contains(key), "{key} not in {acl}");
        }
        assert!(!acl.contains("scoutflow/m1/uav/2/"), "{acl}");
        // A client config has its certificate on the connect side and no policy.
        let v = SecureLink::in_dir(Path::new("/pki"), LinkRole::Vehicle(1));
        let config = Config::from_json5(&v.json5(&client("quic/127.0.0.1:7447")).unwrap()).unwrap();
        assert_eq!(
            config
                .get_json("transport/link/tls/connect_private_key")
                .unwrap(),
            "\"/pki/uav1.key\""
        );
        assert_eq!(config.get_json("access_control/enabled").unwrap(), "false");
    }

    #[test]
    fn quoting_escapes_what_json_needs() {
        assert_eq!(quote("a\"b\\c\n"), "\"a\\\"b\\\\c\\u000a\"");
    }
}
