//! Pictures of an evaluation: coverage over time and one trajectory per row.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use scoutflow_map::Map;
use scoutflow_render::{
    CellMark, CellState, Chart, MapScene, PathMark, Series, render_chart, render_map,
};
use scoutflow_world::{Exploration, World, WorldConfig};

use crate::common::Trial;

/// Mean true area over time of each policy among `trials` (one series per policy).
pub fn coverage_chart(title: &str, trials: &[&Trial]) -> Chart {
    let mut by_policy: BTreeMap<&str, Vec<&Trial>> = BTreeMap::new();
    for t in trials {
        by_policy.entry(t.policy.as_str()).or_default().push(t);
    }
    let series = by_policy
        .into_iter()
        .map(|(policy, ts)| {
            // A trial that ended early keeps its last area for the rest of the time.
            let len = ts.iter().map(|t| t.timeline.len()).max().unwrap_or(0);
            let points = (0..len)
                .map(|i| {
                    let t_s = ts
                        .iter()
                        .find_map(|t| t.timeline.get(i).map(|p| p[0]))
                        .unwrap_or(i as f64);
                    let area: f64 = ts
                        .iter()
                        .map(|t| {
                            t.timeline
                                .get(i)
                                .or(t.timeline.last())
                                .map_or(0.0, |p| p[1])
                        })
                        .sum::<f64>()
                        / ts.len() as f64;
                    [t_s, area]
                })
                .collect();
            Series {
                label: format!("{policy} ({} trials)", ts.len()),
                points,
                dashed: false,
            }
        })
        .collect();
    Chart {
        title: title.to_string(),
        x_label: "time (s)".to_string(),
        y_label: "mean true area searched (%)".to_string(),
        series,
        size_px: (800, 480),
    }
}

/// The map with one trial's flown path and the cells its true trajectory explored.
pub fn trajectory_picture(map: &Map, trial: &Trial) -> Result<Vec<u8>, String> {
    let view_radius_m = trial.view_radius_m;
    let world = World::new(
        map.clone(),
        WorldConfig {
            view_radius_m,
            ..WorldConfig::default()
        },
    );
    let mut ex = Exploration::new(&world);
    for p in &trial.path {
        ex.mark_seen(&world, *p);
    }
    let mut cells = Vec::new();
    for room in 0..map.rooms.len() {
        for (i, c) in world.cells(room).iter().enumerate() {
            let state = match (c.explorable, ex.is_explored(room, i)) {
                (false, _) => CellState::Blocked,
                (true, true) => CellState::Explored,
                (true, false) => CellState::Unexplored,
            };
            cells.push(CellMark {
                center: c.center,
                state,
            });
        }
    }
    let outcome = if trial.collided {
        "COLLIDED"
    } else if trial.completed {
        "done"
    } else {
        "time up"
    };
    let title = format!(
        "{} | {} | {} | seed {} | {:.1} s {outcome}{}",
        trial.policy,
        trial.environment,
        trial.pose,
        trial.seed,
        trial.time_s,
        if trial.area_pct.is_finite() {
            format!(" | true area {:.1} %", trial.area_pct)
        } else {
            String::new()
        }
    );
    let scene = MapScene {
        map,
        cells,
        transit_cells: Vec::new(),
        vehicles: Vec::new(),
        paths: vec![PathMark {
            points: trial.path.clone(),
            color: 0,
        }],
        title,
        px_per_m: 32.0,
    };
    render_map(&scene).map_err(|e| e.to_string())
}

/// Writes a coverage chart per (environment, pose) with search trials, and the first trial's
/// trajectory of each (policy, environment, pose), into `dir`; returns the files written.
pub(crate) fn write_case_pictures(
    trials: &[Trial],
    dir: &Path,
    maps_dir: &Path,
    map_file: impl Fn(&str) -> Option<&'static str>,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let mut groups: BTreeMap<(String, String), Vec<&Trial>> = BTreeMap::new();
    for t in trials {
        groups
            .entry((t.environment.clone(), t.pose.clone()))
            .or_default()
            .push(t);
    }
    for ((env, pose), ts) in &groups {
        if ts.iter().any(|t| t.area_pct.is_finite()) {
            let chart = coverage_chart(&format!("true area over time: {env}, {pose} pose"), ts);
            let png = render_chart(&chart).map_err(|e| e.to_string())?;
            let path = dir.join(format!("coverage-{env}-{pose}.png"));
            std::fs::write(&path, png).map_err(|e| format!("{}: {e}", path.display()))?;
            written.push(path);
        }
        let Some(file) = map_file(env) else { continue };
        let map = scoutflow_map::load_map(&maps_dir.join(file)).map_err(|e| e.to_string())?;
        let mut seen = std::collections::BTreeSet::new();
        for t in ts {
            if seen.insert(t.policy.clone()) {
                let png = trajectory_picture(&map, t)?;
                let path = dir.join(format!("trajectory-{}-{env}-{pose}.png", t.policy));
                std::fs::write(&path, png).map_err(|e| format!("{}: {e}", path.display()))?;
                written.push(path);
            }
        }
    }
    Ok(written)
}
