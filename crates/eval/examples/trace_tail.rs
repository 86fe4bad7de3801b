//! Debug helper: runs one map (clean, or noisy with `--seed S`) with the scripted planner and
//! prints the last samples before the end, with the events.
//!
//! `cargo run -p scoutflow-eval --example trace_tail -- MAP [--seed S] [--last N]`

use std::path::Path;

use scoutflow_map::load_map;
use scoutflow_msg::{HAZARD_RAYS, Pose2};
use scoutflow_runner::{MissionConfig, TraceRecord, read_trace, run_mission};
use scoutflow_vehicle::PoseNoise;
use scoutflow_world::World;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args
        .first()
        .ok_or("usage: trace_tail MAP [--seed S] [--last N]")?;
    let get = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .and_then(|s| s.parse::<u64>().ok())
    };
    let maps_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps");
    let mut cfg = MissionConfig::new(load_map(&maps_dir.join(format!("{name}.yaml")))?);
    if let Some(s) = get("--seed") {
        cfg.noise = PoseNoise::default();
        cfg.seed = s;
    }
    let getf = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .and_then(|s| s.parse::<f64>().ok())
    };
    if let Some(r) = getf("--view-radius") {
        cfg.world.view_radius_m = r;
    }
    if let Some(t) = getf("--threshold") {
        cfg.map_manager.search_threshold = t;
    }
    if let Some(t) = getf("--limit") {
        cfg.time_limit_s = t;
    }
    if let (Some(x), Some(y), Some(yaw)) = (getf("--x"), getf("--y"), getf("--yaw")) {
        cfg.start_pose = Some(Pose2::new(x, y, yaw));
    }
    if let Some(seed) = get("--trial") {
        // A case 1 trial: its start drawn from its seed, as the evaluation does.
        cfg.start_pose = Some(scoutflow_eval::draw_start(&cfg.map, 0, seed, 1.0)?);
        cfg.seed = seed;
    }
    let every = get("--every").unwrap_or(1) as usize;
    let last = get("--last").unwrap_or(40) as usize;
    let mut trace = Vec::new();
    let s = run_mission(&cfg, Some(&mut trace))?;
    let recs = read_trace(trace.as_slice())?;
    let world = World::new(cfg.map.clone(), cfg.world);
    let n = recs.len();
    for r in recs
        .iter()
        .skip(n.saturating_sub(last))
        .step_by(every.max(1))
    {
        match r {
            TraceRecord::Sample(s) => {
                let mut rays = [0.0f32; HAZARD_RAYS];
                let est = Pose2::new(s.est[0], s.est[1], s.est[2]);
                world.hazard_rays(&est, &[], 6.0, &mut rays);
                let (imin, hmin) = rays
                    .iter()
                    .enumerate()
                    .fold((0, f32::MAX), |b, (i, &h)| if h < b.1 { (i, h) } else { b });
                print!(
                    "clear {:5.2} ray {:2}:{:5.2} ",
                    world.clearance_m([s.pose[0], s.pose[1]]),
                    imin,
                    hmin
                );
                println!(
                    "t {:7.2} mode {} room {:2} pose [{:6.2} {:6.2} {:6.2}] vel [{:5.2} {:5.2} {:5.2}] sp [{:5.2} {:5.2} {:5.2}]",
                    s.t,
                    s.mode,
                    s.room,
                    s.pose[0],
                    s.pose[1],
                    s.pose[2],
                    s.vel[0],
                    s.vel[1],
                    s.vel[2],
                    s.sp[0],
                    s.sp[1],
                    s.sp[2]
                )
            }
            TraceRecord::Event { t, what, .. } => println!("event {t:.2} {what}"),
            _ => {}
        }
    }
    println!(
        "completed {} time {:.1} collisions {}",
        s.completed, s.sim_time_s, s.collisions
    );
    Ok(())
}
