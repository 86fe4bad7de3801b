//! The launched four-room mission, side by side: the demo graph (the on-board loop over iceoryx2),
//! `tests/graphs/loop-over-zenoh.yaml` (the same loop with every edge over Zenoh) and
//! `tests/graphs/onboard-group.yaml` (the vehicle's four nodes on one thread of one process, the
//! loop's edges in memory), each launched `RUNS` times, interleaved, in lockstep. Prints one markdown table: pose-to-command
//! latency through the loop (p50, p99), simulated seconds per wall second of the mission loop and
//! of the whole launch (start-up included), and the peak resident memory of every node.
//!
//!   cargo bench --bench launched_loop
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::net::TcpListener;
use std::path::Path;
use std::process::Command;

const RUNS: usize = 3;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let graphs = [
        ("iceoryx2 (dataflow.yaml)", "dataflow.yaml"),
        (
            "Zenoh (loop-over-zenoh.yaml)",
            "tests/graphs/loop-over-zenoh.yaml",
        ),
        (
            "memory, one process group (onboard-group.yaml)",
            "tests/graphs/onboard-group.yaml",
        ),
    ];
    let mut results: Vec<Vec<serde_json::Value>> = vec![Vec::new(); graphs.len()];
    for run in 0..RUNS {
        for (i, (_, graph)) in graphs.iter().enumerate() {
            let port = TcpListener::bind("127.0.0.1:0")
                .unwrap()
                .local_addr()
                .unwrap()
                .port();
            let out = Command::new(env!("CARGO_BIN_EXE_scoutflow"))
                .current_dir(root)
                .args(["launch", graph, "--quiet", "--json", "--health-every", "0"])
                .args([
                    "--mission",
                    &format!("bench{i}-{}-{run}", std::process::id()),
                ])
                .arg("--listen")
                .arg(format!("tcp/127.0.0.1:{port}"))
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{graph}: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            let report: serde_json::Value = String::from_utf8_lossy(&out.stdout)
                .lines()
                .rev()
                .find_map(|l| serde_json::from_str(l).ok())
                .unwrap();
            results[i].push(report);
        }
    }
    println!(
        "\nLaunched four-room mission, clean, lockstep; median of {RUNS} runs each, interleaved\n"
    );
    println!(
        "| on-board loop over | pose->command p50 (us) | p99 (us) | sim s / wall s (loop) | sim s / wall s (with start-up) | peak RSS per node (MiB) |"
    );
    println!("|---|---|---|---|---|---|");
    for (i, (name, _)) in graphs.iter().enumerate() {
        let r = &results[i];
        let f = |key: &str| {
            median(
                r.iter()
                    .map(|x| x["loop_stats"][key].as_f64().unwrap())
                    .collect(),
            )
        };
        let with_startup = median(
            r.iter()
                .map(|x| {
                    x["summary"]["sim_time_s"].as_f64().unwrap() / x["wall_s"].as_f64().unwrap()
                })
                .collect(),
        );
        let rss: Vec<String> = r[0]["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .map(|(n, node)| {
                let kib = median(
                    r.iter()
                        .map(|x| x["nodes"][n]["peak_rss_kib"].as_f64().unwrap_or(0.0))
                        .collect(),
                );
                format!("{} {:.1}", node["id"].as_str().unwrap(), kib / 1024.0)
            })
            .collect();
        println!(
            "| {name} | {:.0} | {:.0} | {:.0}x | {:.0}x | {} |",
            f("pose_to_command_p50_us"),
            f("pose_to_command_p99_us"),
            f("sim_per_wall"),
            with_startup,
            rss.join(", ")
        );
    }
}
