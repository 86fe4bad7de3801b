//! The ground station's live page in a real browser (Debian's headless Chromium, driven over
//! the DevTools protocol): with a swarm that holds for the start order, the station prints its
//! page's URL with the token. Opened without the token, the page follows the station over
//! server-sent events and draws the map and the waiting vehicles, but its Start and Abort, and
//! the same orders sent without the token or with a wrong one, are refused with 401 and the
//! vehicles keep waiting. Opened from the printed URL, a click on Start sets them moving, with
//! their rays and the explored cells drawn; aborts without the token are refused and they fly
//! on; a screenshot is taken; a click on Abort makes them hover and ends the mission. Needs
//! `/usr/bin/chromium` (`.ci/run` installs it and sets SCOUTFLOW_REQUIRE_BROWSER=1, so there a
//! missing browser fails the test; elsewhere the test says it did not run).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use base64::Engine as _;
use serde_json::{Value, json};

mod common;
use common::{Killed, free_port};

const CHROMIUM: &str = "/usr/bin/chromium";

/// Headless Chromium and one page of it, over the DevTools protocol (a WebSocket).
struct Browser {
    _process: Killed,
    ws: tungstenite::WebSocket<TcpStream>,
    session: String,
    next_id: u64,
}

impl Browser {
    fn launch(profile: &Path) -> Self {
        std::fs::create_dir_all(profile).unwrap();
        let process = Killed(
            Command::new(CHROMIUM)
                .args([
                    "--headless",
                    "--no-sandbox",
                    "--disable-gpu",
                    "--disable-quic",
                    "--no-first-run",
                    "--disable-background-networking",
                    "--disable-component-update",
                    "--disable-sync",
                    "--remote-debugging-port=0",
                    "--window-size=1280,800",
                ])
                .arg(format!("--user-data-dir={}", profile.display()))
                .arg("about:blank")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        // Chromium writes its DevTools port and browser path there once it listens.
        let port_file = profile.join("DevToolsActivePort");
        let deadline = Instant::now() + Duration::from_secs(30);
        let (port, path) = loop {
            if let Ok(text) = std::fs::read_to_string(&port_file) {
                let mut lines = text.lines();
                if let (Some(p), Some(path)) = (lines.next(), lines.next()) {
                    break (p.trim().to_string(), path.trim().to_string());
                }
            }
            assert!(Instant::now() < deadline, "Chromium gave no DevTools port");
            std::thread::sleep(Duration::from_millis(100));
        };
        let stream = TcpStream::connect(format!("127.0.0.1:{port}")).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(20)))
            .unwrap();
        let (ws, _) = tungstenite::client(format!("ws://127.0.0.1:{port}{path}"), stream).unwrap();
        let mut b = Self {
            _process: process,
            ws,
            session: String::new(),
            next_id: 0,
        };
        let target = b.call("Target.createTarget", json!({"url": "about:blank"}));
        let target_id = target["targetId"].as_str().unwrap().to_string();
        let attached = b.call(
            "Target.attachToTarget",
            json!({"targetId": target_id, "flatten": true}),
        );
        b.session = attached["sessionId"].as_str().unwrap().to_string();
        b
    }

    /// Sends one DevTools command (to the page once attached) and returns its result.
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if !self.session.is_empty() {
            msg["sessionId"] = json!(self.session);
        }
        self.ws
            .send(tungstenite::Message::text(msg.to_string()))
            .unwrap();
        loop {
            let reply = self.ws.read().unwrap();
            let tungstenite::Message::Text(text) = reply else {
                continue;
            };
            let v: Value = serde_json::from_str(text.as_str()).unwrap();
            if v["id"].as_u64() == Some(id) {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
        }
    }

    /// Evaluates `expr` in the page and returns its value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true, "awaitPromise": true}),
        );
        r["result"]["value"].clone()
    }

    /// Waits until `expr` is true in the page; panics with `what` after `within`.
    fn wait_for(&mut self, expr: &str, within: Duration, what: &str) {
        let deadline = Instant::now() + within;
        while self.eval(expr) != json!(true) {
            let status = self.eval("JSON.stringify(window.scoutflow)");
            assert!(Instant::now() < deadline, "{what}; page state: {status}");
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    /// Clicks the middle of the element `id` with the mouse, as a user does.
    fn click(&mut self, id: &str) {
        let rect = self.eval(&format!(
            "(() => {{ const r = document.getElementById('{id}').getBoundingClientRect(); \
             return [r.x + r.width / 2, r.y + r.height / 2]; }})()"
        ));
        let (x, y) = (rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap());
        for kind in ["mousePressed", "mouseReleased"] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}),
            );
        }
    }

    fn screenshot(&mut self) -> Vec<u8> {
        let r = self.call("Page.captureScreenshot", json!({"format": "png"}));
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().unwrap())
            .unwrap()
    }
}

/// The vehicles' shown positions, by id.
fn positions(b: &mut Browser) -> Vec<(f64, f64)> {
    let v =
        b.eval("window.scoutflow.status.vehicles.map(v => [v.status.pose.x_m, v.status.pose.y_m])");
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

/// `POST path` to the station at `addr`, with `Authorization: auth` if given: the whole answer.
fn post(addr: &str, path: &str, auth: Option<&str>) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let auth = auth
        .map(|a| format!("Authorization: {a}\r\n"))
        .unwrap_or_default();
    write!(
        s,
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\n{auth}Content-Length: 0\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

/// Sends start and abort without the token, with a wrong one, and with the token in another
/// scheme: each must be a 401 that names what is missing. Prints one answer whole.
fn orders_without_the_token_are_refused(http: &str, token: &str) {
    let wrong = format!("Bearer {}", "0".repeat(token.len()));
    let basic = format!("Basic {token}");
    for auth in [None, Some(wrong.as_str()), Some(basic.as_str())] {
        for path in ["/mission/start", "/mission/abort"] {
            let answer = post(http, path, auth);
            assert!(
                answer.starts_with("HTTP/1.1 401 Unauthorized\r\n"),
                "{path} with {auth:?}: {answer}"
            );
            assert!(
                answer.contains("Authorization: Bearer TOKEN"),
                "the 401 does not say what it needs: {answer}"
            );
            if auth.is_none() && path == "/mission/abort" {
                eprintln!("POST {path} without the token:\n{answer}");
            }
        }
    }
}

/// Evaluates, in the page, an order posted with `headers` (JS object literal): its status.
fn page_post_status(b: &mut Browser, path: &str, headers: &str) -> Value {
    b.eval(&format!(
        "fetch('{path}', {{method: 'POST', headers: {headers}}}).then(r => r.status)"
    ))
}

const ALL_WAITING: &str = "!!(window.scoutflow.status && window.scoutflow.status.vehicles.length === 3 && \
    window.scoutflow.status.vehicles.every(v => v.alive && v.status && v.status.mode === 'Waiting') && \
    window.scoutflow.drawn.vehicles === 3)";

#[test]
fn the_live_page_starts_and_aborts_the_swarm_in_a_real_browser() {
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
    let mut swarm = Killed(
        Command::new(exe)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "swarm",
                "--vehicles",
                "3",
                "--speed",
                "2",
                "--hold",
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
            .unwrap(),
    );
    std::thread::sleep(Duration::from_secs(2));
    let mut gs = Killed(
        Command::new(exe)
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
                "120",
            ])
            .env_remove("SCOUTFLOW_HTTP_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // The station's lines, read all along (a full pipe would stall it); the page's URL, with
    // the token, is what an operator opens.
    let said = Arc::new(Mutex::new(Vec::<String>::new()));
    let out = gs.0.stdout.take().unwrap();
    let lines = Arc::clone(&said);
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            lines.lock().unwrap().push(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(20);
    let printed = loop {
        let found = said.lock().unwrap().iter().find_map(|l| {
            l.strip_prefix("ground station: live page ")
                .map(str::to_string)
        });
        if let Some(url) = found {
            break url;
        }
        assert!(
            Instant::now() < deadline,
            "the station printed no live page URL: {:?}",
            said.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let url = format!("http://{http}/");
    let token = printed
        .strip_prefix(&format!("{url}#token="))
        .unwrap_or_else(|| panic!("the page's URL is not {url}#token=...: {printed}"))
        .to_string();
    assert_eq!(token.len(), 32, "a 128-bit token in hex: {token}");
    assert!(token.chars().all(|c| c.is_ascii_hexdigit()), "{token}");
    let said_with = |what: &str| said.lock().unwrap().iter().any(|l| l.contains(what));
    assert!(
        said_with(&format!("'Authorization: Bearer {token}'")),
        "the station did not say how to send orders: {:?}",
        said.lock().unwrap()
    );

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(&mission);
    let mut b = Browser::launch(&dir.join("profile"));
    // Without the token first: the page loads and follows the station (read-only views are
    // open on loopback).
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        b.call("Page.navigate", json!({"url": url}));
        std::thread::sleep(Duration::from_millis(500));
        if b.eval("!!document.getElementById('start')") == json!(true) {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the page never loaded from {url}"
        );
    }
    assert_eq!(b.eval("window.scoutflow.token"), json!(false));

    // Held: the map is drawn, the three vehicles wait at their starts, nothing is explored;
    // the page is fed by the event stream, and never polls /status.
    b.wait_for(
        ALL_WAITING,
        Duration::from_secs(30),
        "the three vehicles never showed as waiting",
    );
    let drawn = b.eval("window.scoutflow.drawn");
    assert!(drawn["walls"].as_u64().unwrap() >= 4, "{drawn}");
    assert_eq!(drawn["explored"], json!(0), "{drawn}");
    let events = b.eval("window.scoutflow.events").as_u64().unwrap();
    assert!(events >= 1, "no status event reached the page");

    // Start and Abort without the token: refused, and said so on the page.
    b.click("start");
    b.wait_for(
        "document.getElementById('order').textContent === 'start refused: 401 (no token)'",
        Duration::from_secs(5),
        "the page did not show the refused start",
    );
    b.click("abort");
    b.wait_for(
        "document.getElementById('order').textContent === 'abort refused: 401 (no token)'",
        Duration::from_secs(5),
        "the page did not show the refused abort",
    );
    let wrong = format!("{{Authorization: 'Bearer ' + '0'.repeat({})}}", token.len());
    for path in ["/mission/start", "/mission/abort"] {
        assert_eq!(page_post_status(&mut b, path, "{}"), json!(401));
        assert_eq!(page_post_status(&mut b, path, &wrong), json!(401));
    }
    orders_without_the_token_are_refused(&http, &token);
    let png = b.screenshot();
    assert_eq!(&png[1..4], b"PNG");
    std::fs::write(dir.join("ground-station-no-token.png"), &png).unwrap();
    // ... and they changed nothing: still waiting, where they were.
    let before = positions(&mut b);
    std::thread::sleep(Duration::from_secs(2));
    b.wait_for(
        ALL_WAITING,
        Duration::from_secs(5),
        "left the waiting state on refused orders",
    );
    let held = positions(&mut b);
    for (p, q) in before.iter().zip(&held) {
        assert!(
            (p.0 - q.0).hypot(p.1 - q.1) < 0.05,
            "moved while held: {p:?} -> {q:?}"
        );
    }
    assert!(
        b.eval("window.scoutflow.events").as_u64().unwrap() > events,
        "the event stream stopped"
    );
    let polled = b.eval(
        "performance.getEntriesByType('resource').filter(e => new URL(e.name).pathname === '/status').length",
    );
    assert_eq!(polled, json!(0), "the page polled /status");
    assert!(swarm.0.try_wait().unwrap().is_none(), "the swarm ended");

    // From the printed URL, as the operator opens it: the page keeps the token and takes it
    // out of the address bar.
    b.call("Page.navigate", json!({"url": "about:blank"}));
    b.call("Page.navigate", json!({"url": printed}));
    std::thread::sleep(Duration::from_millis(500));
    b.wait_for(
        "!!document.getElementById('start') && window.scoutflow.token === true && location.hash === ''",
        Duration::from_secs(10),
        "the page did not take the token from its URL",
    );
    b.wait_for(
        ALL_WAITING,
        Duration::from_secs(10),
        "the page with the token did not show the waiting vehicles",
    );

    // Start: the vehicles move, their rays and the explored cells are drawn.
    b.click("start");
    b.wait_for(
        "document.getElementById('order').textContent === 'start sent'",
        Duration::from_secs(5),
        "the Start button sent nothing",
    );
    const FLYING: &str = "window.scoutflow.status.vehicles.every(v => ['Searching', 'Transit'].includes(v.status.mode))";
    b.wait_for(
        &format!(
            "{FLYING} && window.scoutflow.drawn.rays >= 36 && window.scoutflow.drawn.explored > 20"
        ),
        Duration::from_secs(30),
        "the vehicles did not start searching",
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let flying = positions(&mut b);
        let moved = held
            .iter()
            .zip(&flying)
            .filter(|(p, q)| (p.0 - q.0).hypot(p.1 - q.1) > 0.5)
            .count();
        if moved == 3 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "vehicles moved: {moved} of 3 ({held:?} -> {flying:?})"
        );
        std::thread::sleep(Duration::from_millis(250));
    }

    // Flying: aborts without the token are refused and change nothing: they fly on.
    orders_without_the_token_are_refused(&http, &token);
    assert_eq!(page_post_status(&mut b, "/mission/abort", "{}"), json!(401));
    let before = positions(&mut b);
    std::thread::sleep(Duration::from_secs(2));
    b.wait_for(
        FLYING,
        Duration::from_secs(1),
        "stopped searching on a refused abort",
    );
    let after = positions(&mut b);
    let moved = before
        .iter()
        .zip(&after)
        .filter(|(p, q)| (p.0 - q.0).hypot(p.1 - q.1) > 0.3)
        .count();
    assert!(
        moved >= 2,
        "the vehicles stopped on a refused abort: {before:?} -> {after:?}"
    );
    assert!(swarm.0.try_wait().unwrap().is_none(), "the swarm ended");

    let png = b.screenshot();
    assert_eq!(&png[1..4], b"PNG");
    let shot = dir.join("ground-station.png");
    std::fs::write(&shot, &png).unwrap();
    eprintln!("screenshot: {} ({} bytes)", shot.display(), png.len());

    // Abort with the token: every vehicle hovers, the mission ends with status 3.
    b.click("abort");
    b.wait_for(
        "document.getElementById('order').textContent === 'abort sent'",
        Duration::from_secs(5),
        "the Abort button sent nothing",
    );
    b.wait_for(
        "window.scoutflow.status.vehicles.every(v => v.status.mode === 'Aborted')",
        Duration::from_secs(15),
        "the vehicles did not abort",
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    let code = loop {
        if let Some(s) = swarm.0.try_wait().unwrap() {
            break s.code();
        }
        assert!(
            Instant::now() < deadline,
            "the swarm did not end after the abort"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(code, Some(3), "an aborted swarm exits with 3");
    // The station sent two orders, and said it refused the rest.
    let deadline = Instant::now() + Duration::from_secs(5);
    while !said_with("HTTP request(s) without the token") {
        assert!(
            Instant::now() < deadline,
            "the station did not report the refused requests: {:?}",
            said.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let ordered = said
        .lock()
        .unwrap()
        .iter()
        .filter(|l| l.starts_with("ground station: ordered "))
        .cloned()
        .collect::<Vec<_>>();
    assert_eq!(ordered.len(), 2, "{ordered:?}");
    assert!(
        ordered[0].contains("Start") && ordered[1].contains("Abort"),
        "{ordered:?}"
    );
}
