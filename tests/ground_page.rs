//! The ground station's live page in a real browser (Debian's headless Chromium): it loads,
//! its script fetches the status, and the vehicles it shows move. Needs `/usr/bin/chromium`
//! (`.ci/run` installs it and sets SCOUTFLOW_REQUIRE_BROWSER=1, so there a missing browser
//! fails the test; elsewhere the test says it did not run).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const CHROMIUM: &str = "/usr/bin/chromium";

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Runs headless Chromium on `url` with `extra` flags and a fresh profile; returns stdout.
fn chromium(url: &str, extra: &[&str], profile: &Path) -> String {
    let out = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=3000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .stderr(Stdio::null())
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The x cell of vehicle `id` in the page's table, as the page shows it.
fn shown_x(dom: &str, id: u32) -> Option<String> {
    let row = dom.split(&format!("<td>uav{id}</td>")).nth(1)?;
    let cells: Vec<&str> = row
        .split("<td")
        .skip(1)
        .take(4)
        .map(|c| {
            c.split('>')
                .nth(1)
                .unwrap_or("")
                .split('<')
                .next()
                .unwrap_or("")
        })
        .collect();
    cells.get(3).map(|s| s.to_string())
}

#[test]
fn the_live_page_shows_the_swarm_moving_in_a_real_browser() {
    if !Path::new(CHROMIUM).exists() {
        assert!(
            std::env::var_os("SCOUTFLOW_REQUIRE_BROWSER").is_none(),
            "{CHROMIUM} is missing (apt-get install chromium)"
        );
        eprintln!("not run: {CHROMIUM} is missing (apt-get install chromium)");
        return;
    }
    let mission = format!("gpage{}", std::process::id());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let http = format!("127.0.0.1:{}", free_port());
    let exe = env!("CARGO_BIN_EXE_scoutflow");
    let mut swarm = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "swarm",
            "--vehicles",
            "3",
            "--speed",
            "2",
            "--time-limit",
            "300",
            "--mission",
            &mission,
            "--listen",
            &endpoint,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let mut gs = Command::new(exe)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "ground-station",
            "--connect",
            &endpoint,
            "--mission",
            &mission,
            "--map",
            "maps/case3-four-rooms.yaml",
            "--vehicles",
            "3",
            "--http",
            &http,
            "--duration",
            "60",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(&mission);
    std::fs::create_dir_all(&dir).unwrap();
    let url = format!("http://{http}/");
    let first = chromium(&url, &["--dump-dom"], &dir.join("profile-1"));
    std::thread::sleep(Duration::from_secs(3));
    let second = chromium(&url, &["--dump-dom"], &dir.join("profile-2"));
    let shot = dir.join("ground-station.png");
    chromium(
        &url,
        &[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1000,500",
        ],
        &dir.join("profile-3"),
    );
    gs.kill().unwrap();
    gs.wait().unwrap();
    let pid = nix::unistd::Pid::from_raw(i32::try_from(swarm.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    swarm.wait().unwrap();

    assert!(first.contains(&format!("mission {mission}")), "{first}");
    for id in 0..3 {
        assert!(first.contains(&format!("<td>uav{id}</td>")), "{first}");
    }
    let moved = (0..3).any(|id| {
        let (a, b) = (shown_x(&first, id), shown_x(&second, id));
        a.is_some() && b.is_some() && a != b
    });
    assert!(
        moved,
        "no vehicle moved between the two loads:\n{first}\n{second}"
    );
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(&png[1..4], b"PNG", "a screenshot was taken");
    eprintln!("screenshot: {}", shot.display());
}
