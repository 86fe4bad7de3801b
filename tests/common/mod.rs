//! Helpers the root package's integration tests share (`mod common;` in each test file).
#![allow(dead_code)] // each test file uses a part

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The `scoutflow` binary under test.
pub fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_scoutflow")
}

/// The repository's root (the root package's folder).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A command's stdout and stderr, for an assertion's message.
pub fn text(out: &Output) -> String {
    format!(
        "{}\n--- stderr ---\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The last line of stdout that parses as JSON (`--json`).
pub fn report(out: &Output) -> serde_json::Value {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no JSON report:\n{}", text(out)))
}

/// Flies `scoutflow run --map MAP --noisy --seed SEED --trace INPROC` and asserts that the
/// launched mission's trace at `launched` is the same byte for byte, naming the first line that
/// differs; returns the number of lines.
pub fn assert_trace_is_in_process(map: &str, seed: u64, launched: &Path, inproc: &Path) -> usize {
    assert_same_trace_as_run(
        &["--map", map, "--noisy", "--seed", &seed.to_string()],
        launched,
        inproc,
    )
}

/// Flies `scoutflow run ARGS --trace INPROC` (one vehicle, or a swarm with `--vehicles N`) and
/// asserts that the launched mission's trace at `launched` is the same byte for byte, naming
/// the first line that differs; returns the number of lines.
pub fn assert_same_trace_as_run(args: &[&str], launched: &Path, inproc: &Path) -> usize {
    let run = Command::new(exe())
        .current_dir(root())
        .arg("run")
        .args(args)
        .arg("--trace")
        .arg(inproc)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run));
    let a = std::fs::read_to_string(inproc).unwrap();
    let b = std::fs::read_to_string(launched).unwrap();
    if a != b {
        let first = a
            .lines()
            .zip(b.lines())
            .position(|(x, y)| x != y)
            .unwrap_or(a.lines().count().min(b.lines().count()));
        panic!(
            "traces differ first at line {} (of {} / {}):\nin-process: {:?}\nlaunched:   {:?}",
            first + 1,
            a.lines().count(),
            b.lines().count(),
            a.lines().nth(first),
            b.lines().nth(first)
        );
    }
    a.lines().count()
}

/// A free TCP port on loopback (bound, read, released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A free UDP port on loopback (bound, read, released).
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Kills a child process when dropped, however the test ends.
pub struct Killed(pub Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs a command quietly; whether it succeeded.
pub fn sh(args: &[&str]) -> bool {
    Command::new(args[0])
        .args(&args[1..])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// `GET path` from an HTTP server at `addr`: the whole response (head and body), or `None`
/// when it cannot be had.
pub fn http_get(addr: &str, path: &str) -> Option<String> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).ok()?;
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").as_bytes())
        .ok()?;
    let mut out = String::new();
    s.read_to_string(&mut out).ok()?;
    Some(out)
}

/// A running launch whose output is collected; `lines` gets each line of its stdout.
pub struct Running {
    pub child: Child,
    lines: Receiver<String>,
    output: Arc<Mutex<String>>,
}

impl Running {
    pub fn spawn(mut cmd: Command) -> Self {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let output = Arc::new(Mutex::new(String::new()));
        let (tx, lines) = channel();
        let out = child.stdout.take().unwrap();
        let err = child.stderr.take().unwrap();
        let o = Arc::clone(&output);
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                o.lock().unwrap().push_str(&format!("{line}\n"));
                let _ = tx.send(line);
            }
        });
        let o = Arc::clone(&output);
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                o.lock().unwrap().push_str(&format!("{line}\n"));
            }
        });
        Self {
            child,
            lines,
            output,
        }
    }

    /// Waits for a line of stdout containing `what`.
    pub fn wait_for(&self, what: &str, timeout: Duration) {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Ok(line) = self.lines.recv_timeout(Duration::from_millis(100))
                && line.contains(what)
            {
                return;
            }
        }
        panic!("no {what:?} within {timeout:?}:\n{}", self.text());
    }

    pub fn text(&self) -> String {
        self.output.lock().unwrap().clone()
    }

    /// Waits for the launch to end, failing the test (with `what` and its output) if it has
    /// not by `limit` after `since`.
    pub fn ended_within(&mut self, since: Instant, limit: Duration, what: &str) -> ExitStatus {
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(
                since.elapsed() < limit,
                "{what}: the launch did not end in {limit:?}:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Kills the launcher with SIGKILL (it cannot stop its nodes) and waits up to 5 s for its
    /// `nodes` to stop; kills what is left. How long they took, and those that were left.
    pub fn kill_launcher(&mut self, nodes: &[u32]) -> (Duration, Vec<u32>) {
        self.child.kill().unwrap();
        let killed = Instant::now();
        self.child.wait().unwrap();
        while nodes.iter().any(|&p| runs(p)) && killed.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let took = killed.elapsed();
        let left: Vec<u32> = nodes.iter().copied().filter(|&p| runs(p)).collect();
        for &p in &left {
            let _ = Command::new("kill").args(["-9", &p.to_string()]).status();
        }
        (took, left)
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The processes whose parent is `pid` (from /proc).
pub fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(p) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: the comm may hold spaces, so read after its last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|s| s.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push(p);
        }
    }
    out
}

/// Whether a process runs (a zombie waiting for its reaper does not).
pub fn runs(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            s.rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().next().map(str::to_string))
        })
        .is_some_and(|state| state != "Z" && state != "X")
}

/// A namespace with a veth link to this host; removed on drop.
pub struct Netns {
    /// The namespace's name (`ip netns exec NAME ...`).
    pub name: String,
    host_if: String,
}

impl Netns {
    /// A namespace `sfgs<tag>` and its link; `None` where the machine refuses namespaces.
    /// Returns the host side's address: the namespace's own is `.2` of the same /24.
    pub fn create(tag: u32) -> Option<(Self, String)> {
        let name = format!("sfgs{tag}");
        let host_if = format!("sfh{tag}");
        let ns_if = format!("sfn{tag}");
        let net = format!("10.77.{}", tag % 250);
        let host_ip = format!("{net}.1");
        let ok = sh(&["ip", "netns", "add", &name]);
        if !ok {
            return None;
        }
        let ns = Self {
            name: name.clone(),
            host_if: host_if.clone(),
        };
        let steps: Vec<Vec<String>> = vec![
            vec![
                "ip", "link", "add", &host_if, "type", "veth", "peer", "name", &ns_if,
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec!["ip", "link", "set", &ns_if, "netns", &name]
                .into_iter()
                .map(String::from)
                .collect(),
            vec![
                "ip".into(),
                "addr".into(),
                "add".into(),
                format!("{host_ip}/24"),
                "dev".into(),
                host_if.clone(),
            ],
            vec!["ip", "link", "set", &host_if, "up"]
                .into_iter()
                .map(String::from)
                .collect(),
            vec![
                "ip".into(),
                "netns".into(),
                "exec".into(),
                name.clone(),
                "ip".into(),
                "addr".into(),
                "add".into(),
                format!("{net}.2/24"),
                "dev".into(),
                ns_if.clone(),
            ],
            vec![
                "ip", "netns", "exec", &name, "ip", "link", "set", &ns_if, "up",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec![
                "ip", "netns", "exec", &name, "ip", "link", "set", "lo", "up",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
        ];
        for step in &steps {
            let args: Vec<&str> = step.iter().map(String::as_str).collect();
            if !sh(&args) {
                return None;
            }
        }
        Some((ns, host_ip))
    }
}

impl Netns {
    /// Cuts the link (the host side of the veth pair goes down): the namespace's processes
    /// keep running but reach nothing.
    pub fn cut(&self) -> bool {
        sh(&["ip", "link", "set", &self.host_if, "down"])
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        sh(&["ip", "netns", "del", &self.name]);
        sh(&["ip", "link", "del", &self.host_if]);
    }
}

/// Sends SIGKILL to `pid`.
pub fn sigkill(pid: u32) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
}

/// Waits (at most 90 s) until the fleet simulator of the launch whose run folder is `run_dir`
/// has sent its first tick (its log says so).
pub fn wait_fleet_ticking(run_dir: &Path) {
    let log = run_dir.join("logs").join("simulator.log");
    let t0 = Instant::now();
    while !std::fs::read_to_string(&log).is_ok_and(|l| l.contains("ready; tick 0")) {
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "the fleet never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}
