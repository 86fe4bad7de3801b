//! On-board loop latency, pose -> command round trips between two processes: iceoryx2 with
//! event-based waiting beside Zenoh peer to peer on loopback (tcp/127.0.0.1, multicast
//! scouting off, postcard encode and decode included), in one run. Prints a markdown table;
//! one-way is half the round trip.
//!
//! `cargo bench -p scoutflow-transport --bench loop_latency`; `LOOP_N` (default 5000) round trips,
//! `LOOP_GAP_US` (default 200) microseconds between them. The bench re-executes itself with
//! `LOOP_ROLE` set for the echo process.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use scoutflow_transport::probe::{self, quantile};
use scoutflow_transport::{VehicleScope, ZenohOptions};

const ROLE: &str = "LOOP_ROLE";
const MISSION: &str = "LOOP_MISSION";
const PORT: &str = "LOOP_PORT";
const IDLE: Duration = Duration::from_secs(20);
const CONNECT: Duration = Duration::from_secs(30);

type BenchResult<T> = Result<T, Box<dyn std::error::Error>>;

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn child(role: &str) -> BenchResult<()> {
    let scope = VehicleScope::new(&std::env::var(MISSION)?, 0)?;
    let report = match role {
        "ipc" => probe::ipc_echo(&scope, IDLE)?,
        _ => {
            let options = ZenohOptions {
                mode: Default::default(),
                listen: vec![format!("tcp/127.0.0.1:{}", std::env::var(PORT)?)],
                ..ZenohOptions::default()
            };
            let session = options.open()?;
            probe::zenoh_echo(&session, &scope, IDLE)?
        }
    };
    eprintln!("echo ({role}): answered {}", report.answered);
    Ok(())
}

fn spawn(role: &str, mission: &str, port: u16) -> BenchResult<Child> {
    Ok(Command::new(std::env::current_exe()?)
        .env(ROLE, role)
        .env(MISSION, mission)
        .env(PORT, port.to_string())
        .spawn()?)
}

fn finish(mut c: Child) -> BenchResult<()> {
    let deadline = Instant::now() + Duration::from_secs(30);
    while c.try_wait()?.is_none() {
        if Instant::now() > deadline {
            c.kill()?;
            return Err("echo process did not exit".into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

fn us(d: Option<Duration>) -> f64 {
    d.map_or(f64::NAN, |d| d.as_secs_f64() * 1e6)
}

fn row(name: &str, rtts: &[Duration]) -> String {
    let p50 = us(quantile(rtts, 0.5));
    let p99 = us(quantile(rtts, 0.99));
    let max = us(quantile(rtts, 1.0));
    format!(
        "| {name} | {} | {p50:.1} | {p99:.1} | {:.1} | {:.1} | {max:.1} |",
        rtts.len(),
        p50 / 2.0,
        p99 / 2.0
    )
}

fn main() -> BenchResult<()> {
    scoutflow_transport::init_iceoryx2_logging();
    if let Ok(role) = std::env::var(ROLE) {
        return child(&role);
    }
    let n = env_or("LOOP_N", 5000) as usize;
    let gap = Duration::from_micros(env_or("LOOP_GAP_US", 200));
    let mission = format!("bench{}", std::process::id());
    let scope = VehicleScope::new(&mission, 0)?;

    let echo = spawn("ipc", &mission, 0)?;
    let ipc = probe::ipc_round_trips(&scope, n, gap, CONNECT)?;
    finish(echo)?;
    scoutflow_transport::clean_domain(&scope)?;

    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let echo = spawn("zenoh", &mission, port)?;
    let options = ZenohOptions {
        mode: Default::default(),
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..ZenohOptions::default()
    };
    let session = options.open()?;
    let zenoh = probe::zenoh_round_trips(&session, &scope, n, gap, CONNECT)?;
    finish(echo)?;

    println!(
        "\npose -> command round trips between two processes, {n} each, {} us apart\n",
        gap.as_micros()
    );
    println!(
        "| transport | samples | round trip p50 (us) | round trip p99 (us) | one-way p50 (us) | one-way p99 (us) | max round trip (us) |"
    );
    println!("|---|---|---|---|---|---|---|");
    println!("{}", row("iceoryx2, event wait", &ipc));
    println!("{}", row("zenoh tcp loopback, postcard", &zenoh));
    Ok(())
}
