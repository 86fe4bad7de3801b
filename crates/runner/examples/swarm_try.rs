//! Scratch: one swarm mission, printed.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use scoutflow_local_planner::LocalPlanner;
use scoutflow_runner::{Kill, MissionConfig, SwarmConfig, run_swarm};
use scoutflow_vehicle::PoseNoise;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let map = scoutflow_map::load_map(std::path::Path::new(&a[1])).unwrap();
    let n: usize = a[2].parse().unwrap();
    let seeds: Vec<u64> = a[3].split(',').map(|s| s.parse().unwrap()).collect();
    let kill_frac: Option<f64> = a.get(4).map(|s| s.parse().unwrap());
    for seed in seeds {
        let mut mc = MissionConfig::new(map.clone());
        mc.noise = PoseNoise::default();
        mc.seed = seed;
        let mut cfg = SwarmConfig::new(mc, n);
        let limits = cfg.mission.limits;
        let mut s = run_swarm(&cfg, &|| LocalPlanner::scripted(limits)).unwrap();
        if let Some(f) = kill_frac {
            cfg.kill = Some(Kill {
                vehicle: 1,
                at_s: (f * s.sim_time_s / 0.05).round() * 0.05,
            });
            s = run_swarm(&cfg, &|| LocalPlanner::scripted(limits)).unwrap();
        }
        let per: Vec<String> = s
            .per_vehicle
            .iter()
            .map(|v| {
                format!(
                    "{:?}{}{} end({:.1},{:.1})",
                    v.searched,
                    v.collided
                        .map(|(t, p)| format!(" X@{t:.1}({:.1},{:.1})", p[0], p[1]))
                        .unwrap_or_default(),
                    if v.killed { " K" } else { "" },
                    v.path.last().unwrap()[0],
                    v.path.last().unwrap()[1]
                )
            })
            .collect();
        if std::env::var_os("PATH_DUMP").is_some() {
            for (k, p) in s.per_vehicle[0].path.iter().enumerate().step_by(10) {
                if k as f64 * 0.2 > 30.0 && (k as f64 * 0.2) < 60.0 {
                    eprintln!("t={:.1} ({:.2},{:.2})", k as f64 * 0.2, p[0], p[1]);
                }
            }
        }
        println!(
            "seed {seed} kill {:?} completed={} t={:.1} rooms={:?} | {}",
            cfg.kill.map(|k| k.at_s),
            s.completed,
            s.sim_time_s,
            s.room_searched_at_s
                .iter()
                .map(|t| t.map(|t| t.round()))
                .collect::<Vec<_>>(),
            per.join(" | ")
        );
    }
}
