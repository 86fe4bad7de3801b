//! Case 3 in process, the default evaluation: prints the table, then where the time of every
//! mission that misses the goal went (all missions with `--breakdown`), from its trace; the
//! traces are written to `--traces DIR` as JSON Lines.
//!
//! `cargo run -p scoutflow-eval --example case3 -- [--breakdown] [--out DIR] [--traces DIR]`

use std::path::{Path, PathBuf};

use scoutflow_eval::{Case3Options, PaperReference, eval_case3, scripted_contender};
use scoutflow_map::{CELL_SIZE_M, load_map};
use scoutflow_runner::{MissionConfig, TraceRecord, read_trace, run_mission};
use scoutflow_vehicle::{Limits, PoseNoise};
use scoutflow_world::{Exploration, World, bounds};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let all = args.iter().any(|a| a == "--breakdown");
    let out = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1));
    let traces = args
        .iter()
        .position(|a| a == "--traces")
        .and_then(|i| args.get(i + 1));
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let opts = Case3Options {
        maps_dir: repo.join("maps"),
        ..Case3Options::default()
    };
    let paper = PaperReference::load(&repo.join("data/paper/walker2019.json"))?;
    let mut report = eval_case3(&opts, &[scripted_contender(Limits::default())], &mut |r| {
        eprintln!(
            "  {} {} seed {}: {:?} s, bound {:.1} s",
            r.world, r.pose, r.seed, r.time_s, r.bound_s
        );
    })?;
    report.attach_paper(Some(&paper));
    println!("{}", report.markdown(Some(&paper)));
    if let Some(dir) = out {
        for f in report.write_pictures(&PathBuf::from(dir), &opts.maps_dir)? {
            eprintln!("wrote {}", f.display());
        }
    }
    for r in report.rows.iter().filter(|r| all || !r.meets_goal()) {
        let map = load_map(&opts.maps_dir.join(format!("{}.yaml", r.world)))?;
        let mut cfg = MissionConfig::new(map);
        cfg.seed = r.seed;
        cfg.noise = PoseNoise::when(r.pose == "noisy");
        let mut trace = Vec::new();
        let s = run_mission(&cfg, Some(&mut trace))?;
        assert_eq!(
            s.completed.then_some(s.sim_time_s),
            r.time_s,
            "the rerun is the same mission"
        );
        if let Some(dir) = traces {
            std::fs::create_dir_all(dir)?;
            std::fs::write(
                Path::new(dir).join(format!("{}-{}-{}.jsonl", r.world, r.pose, r.seed)),
                &trace,
            )?;
        }
        breakdown(
            &format!("{} {} seed {}", r.world, r.pose, r.seed),
            &cfg,
            &trace,
        )?;
    }
    Ok(())
}

/// One stretch of one mode: mode, room, start and end time, new true cells, distance flown.
struct Stretch {
    mode: u8,
    room: usize,
    t0: f64,
    t1: f64,
    cells: usize,
    dist_m: f64,
    from: [f64; 2],
    fast_s: f64,
}

/// Splits a trace into stretches of one mode and room, with the true cells each one explored,
/// and sets each beside its share of the bound.
fn breakdown(
    name: &str,
    cfg: &MissionConfig,
    trace: &[u8],
) -> Result<(), Box<dyn std::error::Error>> {
    let world = World::new(cfg.map.clone(), cfg.world);
    let mut ex = Exploration::new(&world);
    let mut runs: Vec<Stretch> = Vec::new();
    let mut last: Option<[f64; 2]> = None;
    let mut bound_s = f64::NAN;
    for rec in read_trace(trace)? {
        let s = match rec {
            TraceRecord::Sample(s) => s,
            TraceRecord::Summary(v) => {
                bound_s = v["bound_s"].as_f64().unwrap_or(f64::NAN);
                continue;
            }
            _ => continue,
        };
        let p = [s.pose[0], s.pose[1]];
        let new = ex.mark_seen(&world, p);
        let d = last.map_or(0.0, |q| (p[0] - q[0]).hypot(p[1] - q[1]));
        last = Some(p);
        // Faster than any single axis allows: flying body-diagonally.
        let fast = if s.vel[0].hypot(s.vel[1]) > 0.55 {
            cfg.dt_s
        } else {
            0.0
        };
        match runs.last_mut() {
            Some(r) if r.mode == s.mode && r.room == s.room => {
                r.t1 = s.t + cfg.dt_s;
                r.cells += new;
                r.dist_m += d;
                r.fast_s += fast;
            }
            _ => runs.push(Stretch {
                mode: s.mode,
                room: s.room,
                t0: s.t,
                t1: s.t + cfg.dt_s,
                cells: new,
                dist_m: d,
                from: p,
                fast_s: fast,
            }),
        }
    }
    let r_m = cfg.world.view_radius_m;
    let v = scoutflow_vehicle::top_ground_speed_mps(cfg.model, &cfg.limits);
    let sweep_bound = |room: usize| {
        let area = cfg.map_manager.search_threshold
            * world.explorable_count(room) as f64
            * CELL_SIZE_M
            * CELL_SIZE_M;
        bounds::sweep_bound_s(area, r_m, v)
    };
    let per_mode = |m: u8| {
        0.0 + runs
            .iter()
            .filter(|r| r.mode == m)
            .map(|r| r.t1 - r.t0)
            .sum::<f64>()
    };
    let sweep_total: f64 = (0..world.map().rooms.len()).map(sweep_bound).sum();
    let transit_bound = bound_s - sweep_total;
    let (search, transit) = (per_mode(1), per_mode(2));
    println!(
        "\n### {name}: {:.1} s (bound {bound_s:.1} s) = idle {:.1} + search {search:.1} (bound {sweep_total:.1}, x{:.2}) + transit {transit:.1} (bound {transit_bound:.1}, x{:.2})",
        per_mode(0) + search + transit,
        per_mode(0),
        search / sweep_total,
        transit / transit_bound
    );
    println!(
        "| mode | room | from (s) | time (s) | bound (s) | time / bound | flown (m) | mean speed (m/s) | time > 0.55 m/s (s) | new true cells | area per metre (m2/m, ideal {:.1}) |\n|---|---|---|---|---|---|---|---|---|---|---|",
        2.0 * r_m
    );
    for s in &runs {
        let dt = s.t1 - s.t0;
        let bound = match s.mode {
            1 => sweep_bound(s.room),
            2 => world
                .transit_route(s.from, s.room)
                .map_or(f64::NAN, |r| r.length_m / v),
            _ => 0.0,
        };
        let mode = ["idle", "search", "transit"]
            .get(usize::from(s.mode))
            .copied()
            .unwrap_or("?");
        let ratio = if bound > 0.0 {
            format!("{:.2}", dt / bound)
        } else {
            "-".into()
        };
        println!(
            "| {mode} | {} | {:.1} | {dt:.1} | {bound:.1} | {ratio} | {:.1} | {:.2} | {:.1} | {} | {:.2} |",
            world.map().rooms[s.room].id,
            s.t0,
            s.dist_m,
            s.dist_m / dt.max(1e-9),
            s.fast_s,
            s.cells,
            s.cells as f64 * CELL_SIZE_M * CELL_SIZE_M / s.dist_m.max(1e-9)
        );
    }
    Ok(())
}
