//! A secured launched swarm (`scoutflow swarm --tls DIR`): every session is a mutual-TLS client
//! of the router, which enforces the mission's access policy (docs/security.md). The mission
//! completes over TLS; a ground station with the `ground` certificate follows it (vehicles,
//! progress, the merged map); a ground station without a certificate cannot join.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{Killed, free_port, free_udp_port, http_get};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// The mission's certificates in `dir`, named as docs/security.md makes them.
fn make_pki(dir: &Path, clients: &[&str]) {
    std::fs::create_dir_all(dir).unwrap();
    let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name
        .push(DnType::CommonName, "scoutflow test CA");
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_key = KeyPair::generate().unwrap();
    std::fs::write(dir.join("ca.pem"), ca.self_signed(&ca_key).unwrap().pem()).unwrap();
    let issuer = Issuer::new(ca, ca_key);
    let issue = |cn: &str, server: bool| {
        let sans = if server {
            vec!["127.0.0.1".to_string(), "localhost".to_string()]
        } else {
            Vec::new()
        };
        let mut p = CertificateParams::new(sans).unwrap();
        p.distinguished_name.push(DnType::CommonName, cn);
        p.use_authority_key_identifier_extension = true;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![if server {
            ExtendedKeyUsagePurpose::ServerAuth
        } else {
            ExtendedKeyUsagePurpose::ClientAuth
        }];
        let key = KeyPair::generate().unwrap();
        let cert = p.signed_by(&key, &issuer).unwrap();
        std::fs::write(dir.join(format!("{cn}.pem")), cert.pem()).unwrap();
        std::fs::write(dir.join(format!("{cn}.key")), key.serialize_pem()).unwrap();
    };
    issue("router", true);
    for c in clients {
        issue(c, false);
    }
}

#[test]
fn a_secured_swarm_completes_and_only_a_certified_station_joins() {
    let mission = format!("tls{}", std::process::id());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(&mission);
    make_pki(&dir, &["observer", "uav0", "uav1", "ground"]);
    let log = dir.join("swarm.log");
    let endpoint = format!("quic/127.0.0.1:{}", free_udp_port());
    let exe = env!("CARGO_BIN_EXE_scoutflow");
    let mut swarm = Killed(
        Command::new(exe)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["swarm", "--vehicles", "2", "--speed", "5", "--json"])
            .args(["--mission", &mission, "--listen", &endpoint, "--tls"])
            .arg(&dir)
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap(),
    );
    // The swarm's log (router, simulator and vehicles), shown when an assertion fails.
    let log_tail = || {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let lines: Vec<&str> = text
            .lines()
            .filter(|l| !l.contains("can be read by other"))
            .collect();
        lines[lines.len().saturating_sub(30)..].join("\n")
    };
    std::thread::sleep(Duration::from_secs(2));
    // A station without a certificate: the router refuses it, it cannot join.
    let refused = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "ground-station",
            "--connect",
            &endpoint,
            "--mission",
            &mission,
        ])
        .args(["--map", "maps/case3-four-rooms.yaml", "--vehicles", "2"])
        .args(["--duration", "3"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&refused.stdout);
    assert!(
        !refused.status.success() && !said.contains("uav0") && !said.contains("uav1"),
        "a station without a certificate joined: {said}"
    );
    // The certified station follows the swarm.
    let http = format!("127.0.0.1:{}", free_port());
    let _gs = Killed(
        Command::new(exe)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "ground-station",
                "--connect",
                &endpoint,
                "--mission",
                &mission,
            ])
            .args(["--map", "maps/case3-four-rooms.yaml", "--vehicles", "2"])
            .args(["--http", &http, "--duration", "120", "--tls"])
            .arg(&dir)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    let seen = loop {
        let status = http_get(&http, "/status")
            .and_then(|r| r.split_once("\r\n\r\n").map(|(_, body)| body.to_string()))
            .and_then(|b| serde_json::from_str::<serde_json::Value>(&b).ok());
        if let Some(s) = status {
            let live = s["vehicles"].as_array().map_or(0, |v| {
                v.iter()
                    .filter(|v| v["alive"] == true && !v["status"].is_null())
                    .count()
            });
            if live == 2 && s["merged_cells"].as_u64().unwrap_or(0) > 20 {
                break s;
            }
        }
        assert!(
            Instant::now() < deadline,
            "the certified station never saw the two vehicles and their map; the swarm's log:\n{}",
            log_tail()
        );
        std::thread::sleep(Duration::from_millis(250));
    };
    // The secured mission completes.
    let deadline = Instant::now() + Duration::from_secs(90);
    let code = loop {
        if let Some(s) = swarm.0.try_wait().unwrap() {
            break s.code();
        }
        assert!(
            Instant::now() < deadline,
            "the secured swarm did not finish; its log:\n{}",
            log_tail()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut out = String::new();
    swarm
        .0
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let report: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| {
        panic!(
            "the swarm (exit {code:?}) printed no report ({e}): {out:?}; its log:\n{}",
            log_tail()
        )
    });
    assert_eq!(code, Some(0), "{report}");
    assert_eq!(report["completed"], true, "{report}");
    assert_eq!(report["collisions"], 0, "{report}");
    eprintln!(
        "secured swarm: completed in {} s sim; the station saw {} merged cells mid-mission",
        report["sim_time_s"], seen["merged_cells"]
    );
}
