//! One collection of an imitation data set, as `scoutflow collect KIND` runs it: which rooms
//! and starts are drawn, who flies, who labels, and the `PREFIX.bin` + `PREFIX.json` written.
//!
//! Six kinds (the six `dart_collect*` examples they replaced, argument for argument;
//! docs/imitation.md, "Collecting"):
//!
//! | kind | flies | labels | rooms |
//! | --- | --- | --- | --- |
//! | [`Kind::Search`] | scripted search + action noise (DART) | its clean action | random, every 5th a case 1 room |
//! | [`Kind::SearchObstacle`] | the same | action or target | random with a box (`p_obstacle`), every `shipped_every`-th the case 1 one-obstacle room |
//! | [`Kind::SearchLanes`] | lane search + noise, small camera | action, target or goal | random, both case 1 rooms |
//! | [`Kind::Transit`] | scripted transit + noise | action or target | one map, random start and target rooms |
//! | [`Kind::Cover`] | the privileged teacher ([`crate::cover`]) + noise, or a learner (DAgger) | the teacher's goal | as `SearchLanes` (only `case1-empty` without boxes) |
//! | [`Kind::Dagger`] | a learner (DAgger), the expert mixed in with `beta` | the scripted search's target, or the lane search's goal | as `SearchObstacle`, or `SearchLanes` with a view radius |
//!
//! Every collection is seeded: one seed gives one file, whatever the thread count.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use scoutflow_local_planner::lanes::LaneSearch;
use scoutflow_local_planner::recording::{ActionNoise, RecordBuffer};
use scoutflow_local_planner::scripted::{ScriptedSearch, ScriptedTransit};
use scoutflow_local_planner::{LocalPlanner, LocalPolicy};
use scoutflow_map::{Map, load_map};
use scoutflow_runner::{Goal, run_mission_watched, run_mission_with};

use crate::cover::{CoverParams, CoverSearch, CoverSource, CoverView, watch};
use crate::dataset::{
    Collected, DART_TRANSIT_EXPERT_D_SAFE_M, DaggerRecorder, DatasetHeader, Episode, EpisodeRows,
    Label, RoomSet, START_CLEARANCE_M, SearchExpert, TargetRecorder, TransitEpisode,
    collect_episode, collect_labelled_with, collect_parallel, collect_transit_labelled,
    draw_episodes_in, draw_generated_transit_episodes, draw_transit_episodes, episode_config,
    write_and_report,
};
use crate::learner::Learner;

/// A search episode's length, seconds.
pub const SEARCH_TIME_LIMIT_S: f64 = 180.0;
/// A transit episode's length, seconds.
pub const TRANSIT_TIME_LIMIT_S: f64 = 120.0;

/// What to collect and where to write it.
#[derive(Debug, Clone)]
pub struct Collection {
    /// `PREFIX`: the data set goes to `PREFIX.bin` and `PREFIX.json` (folders made as needed).
    pub out: PathBuf,
    /// Episodes to fly (at least 1).
    pub episodes: usize,
    /// Seed of the episode draw (a tuning seed: SPEC.md "Seeds and held-out sets").
    pub seed: u64,
    /// Worker threads (at least 1); the rows do not depend on it.
    pub threads: usize,
    /// The folder holding `case1-empty.yaml` and `case1-one-obstacle.yaml` (the search kinds'
    /// shipped rooms).
    pub maps_dir: PathBuf,
    /// The command recorded in the header.
    pub command: String,
    /// A progress line on stderr (episodes done, elapsed, time left) and a last report line.
    pub progress: bool,
    /// Where the random rooms come from (the search kinds; transit flies its map).
    pub rooms: RoomSet,
    /// The kind and its own settings.
    pub kind: Kind,
}

/// The six kinds of data set.
#[derive(Debug, Clone)]
pub enum Kind {
    /// The scripted search with noise on its actions (DART), action labels; random rooms (a box
    /// in half of them) and, every fifth episode, the two case 1 rooms in turn.
    Search {
        /// Action noise sigma on every component, m/s (and rad/s).
        noise: f32,
    },
    /// The scripted search (DART) with one-obstacle rooms weighted up.
    SearchObstacle {
        /// Action noise sigma, as in [`Kind::Search`].
        noise: f32,
        /// Probability that a random room holds the box.
        p_obstacle: f64,
        /// Every this many episodes (0: never), `case1-one-obstacle.yaml`.
        shipped_every: usize,
        /// [`Label::Action`] or [`Label::Target`].
        label: Label,
    },
    /// The lane search (DART), lanes and camera at one view radius.
    SearchLanes {
        /// Action noise sigma.
        noise: f32,
        /// Probability that a random room holds the box.
        p_obstacle: f64,
        /// Every this many episodes (0: never), the two case 1 rooms in turn.
        shipped_every: usize,
        /// Any [`Label`].
        label: Label,
        /// View radius, metres.
        view_radius_m: f64,
        /// Lanes along the body's 135 / 315 degree diagonal instead of the nearest wall.
        fixed_axis: bool,
    },
    /// The scripted transit (DART) in one map, from a random start room to another room.
    Transit {
        /// Action noise sigma.
        noise: f32,
        /// The map (at least two rooms).
        map: PathBuf,
        /// [`Label::Action`] or [`Label::Target`].
        label: Label,
    },
    /// The privileged coverage teacher ([`crate::cover`]), goal labels: DART (the teacher flies
    /// with noise) or, with a learner, DAgger (the learner flies; the teacher with probability
    /// `beta` a step).
    Cover {
        /// Action noise sigma of DART; none (or 0) with a learner.
        noise: Option<f32>,
        /// Probability that a random room holds the box.
        p_obstacle: f64,
        /// Every this many episodes (0: never), a case 1 room (only `case1-empty` when
        /// `p_obstacle` is 0).
        shipped_every: usize,
        /// View radius of the camera and the teacher, metres.
        view_radius_m: f64,
        /// What the teacher reads.
        source: CoverSource,
        /// The teacher's tuning (its `view_radius_m` is replaced by the one above).
        params: CoverParams,
        /// The learner's policy file (ONNX) or MLP weights JSON: DAgger.
        learner: Option<PathBuf>,
        /// With a learner, the probability a step that the teacher flies (default 0).
        beta: Option<f64>,
    },
    /// A DAgger round of the scripted search (target labels) or, with a view radius, of the
    /// lane search (goal labels): the learner flies, the expert labels every step.
    Dagger {
        /// The learner's MLP weights JSON or policy file (ONNX).
        learner: PathBuf,
        /// Probability that a random room holds the box.
        p_obstacle: f64,
        /// Every this many episodes (0: never), the shipped room(s).
        shipped_every: usize,
        /// Probability a step that the expert flies instead of the learner.
        beta: f64,
        /// The lane search at this view radius (camera too) instead of the scripted search.
        view_radius_m: Option<f64>,
    },
}

impl Kind {
    /// The kind's name on the command line (`scoutflow collect NAME`).
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Search { .. } => "search",
            Kind::SearchObstacle { .. } => "search-obstacle",
            Kind::SearchLanes { .. } => "search-lanes",
            Kind::Transit { .. } => "transit",
            Kind::Cover { .. } => "cover",
            Kind::Dagger { .. } => "dagger",
        }
    }
}

fn check_noise(noise: f32) -> Result<(), String> {
    if noise.is_finite() && noise >= 0.0 {
        Ok(())
    } else {
        Err(format!(
            "--noise {noise}: must be a number of m/s, 0 or more"
        ))
    }
}

fn check_probability(flag: &str, p: f64) -> Result<(), String> {
    if (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(format!("{flag} {p}: must be in [0, 1]"))
    }
}

fn check_radius(r: f64) -> Result<(), String> {
    if r.is_finite() && r > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "--view-radius {r}: must be a positive number of metres"
        ))
    }
}

fn check_label(label: Label, allowed: &[Label], kind: &str) -> Result<(), String> {
    if allowed.contains(&label) {
        Ok(())
    } else {
        let names: Vec<&str> = allowed.iter().map(|l| l.as_str()).collect();
        Err(format!(
            "--label {}: {kind} takes {}",
            label.as_str(),
            names.join(" or ")
        ))
    }
}

impl Collection {
    /// Every setting checked, each refusal naming the flag and the reason.
    pub fn check(&self) -> Result<(), String> {
        if self.episodes == 0 {
            return Err("--episodes 0: collect at least one episode".into());
        }
        if self.threads == 0 {
            return Err("--threads 0: at least one thread".into());
        }
        let kind = self.kind.name();
        scoutflow_runner::seeds::tuning_seeds(&format!("scoutflow collect {kind}"), self.seed, 1)
            .map_err(|e| e.to_string())?;
        match &self.kind {
            Kind::Search { noise } => check_noise(*noise),
            Kind::SearchObstacle {
                noise,
                p_obstacle,
                label,
                ..
            } => {
                check_noise(*noise)?;
                check_probability("--p-obstacle", *p_obstacle)?;
                check_label(*label, &[Label::Action, Label::Target], kind)
            }
            Kind::SearchLanes {
                noise,
                p_obstacle,
                view_radius_m,
                ..
            } => {
                check_noise(*noise)?;
                check_probability("--p-obstacle", *p_obstacle)?;
                check_radius(*view_radius_m)
            }
            Kind::Transit { noise, label, .. } => {
                check_noise(*noise)?;
                check_label(*label, &[Label::Action, Label::Target], kind)
            }
            Kind::Cover {
                noise,
                p_obstacle,
                view_radius_m,
                params,
                learner,
                beta,
                ..
            } => {
                check_probability("--p-obstacle", *p_obstacle)?;
                check_radius(*view_radius_m)?;
                for (flag, v) in [
                    ("--wall", params.wall_m),
                    ("--end-wall", params.end_wall_m),
                    ("--d-safe", params.d_safe_m),
                    ("--brake", params.brake_mps2),
                    ("--lag", params.lag_s),
                ] {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(format!("{flag} {v}: must be a positive number"));
                    }
                }
                for (flag, v) in [
                    ("--aim-clear", params.aim_clear_m),
                    ("--pass-clear", params.pass_clear_m),
                ] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(format!("{flag} {v}: must be a positive number of metres"));
                    }
                }
                match (learner, noise, beta) {
                    (None, _, Some(_)) => Err(
                        "--beta: only with --learner (a DAgger round); without it the teacher flies alone (DART)"
                            .into(),
                    ),
                    (Some(_), Some(n), _) if *n != 0.0 => Err(format!(
                        "--noise {n}: with --learner the learner flies without noise (give no --noise, or 0)"
                    )),
                    (_, n, b) => {
                        check_noise(n.unwrap_or(0.0))?;
                        check_probability("--beta", b.unwrap_or(0.0))
                    }
                }
            }
            Kind::Dagger {
                p_obstacle,
                beta,
                view_radius_m,
                ..
            } => {
                check_probability("--p-obstacle", *p_obstacle)?;
                check_probability("--beta", *beta)?;
                view_radius_m.map_or(Ok(()), check_radius)
            }
        }
    }

    /// The episodes: every `shipped_every`-th in a shipped room, the others in the collection's
    /// random rooms.
    fn draw(&self, shipped: &[Map], shipped_every: usize, p_obstacle: f64) -> Vec<Episode> {
        draw_episodes_in(
            self.seed,
            self.episodes,
            shipped,
            shipped_every,
            p_obstacle,
            self.rooms,
        )
    }

    fn shipped(&self, names: &[&str]) -> Result<Vec<Map>, String> {
        names
            .iter()
            .map(|name| {
                let path = self.maps_dir.join(name);
                load_map(&path).map_err(|e| {
                    format!(
                        "{e} (the shipped rooms are read from --maps DIR, default maps: run from the repository root or give --maps)"
                    )
                })
            })
            .collect()
    }

    /// Checks, flies every episode, writes `PREFIX.bin` and `PREFIX.json` and returns the
    /// header written.
    pub fn run(&self) -> Result<DatasetHeader, String> {
        self.check()?;
        let (collected, header, figure) = match &self.kind {
            Kind::Search { noise } => self.search(*noise)?,
            Kind::SearchObstacle {
                noise,
                p_obstacle,
                shipped_every,
                label,
            } => self.search_obstacle(*noise, *p_obstacle, *shipped_every, *label)?,
            Kind::SearchLanes {
                noise,
                p_obstacle,
                shipped_every,
                label,
                view_radius_m,
                fixed_axis,
            } => self.search_lanes(
                *noise,
                *p_obstacle,
                *shipped_every,
                *label,
                SearchExpert::Lanes {
                    view_radius_m: *view_radius_m,
                    fixed_axis: *fixed_axis,
                },
            )?,
            Kind::Transit { noise, map, label } => self.transit(*noise, map, *label)?,
            Kind::Cover { .. } => self.cover()?,
            Kind::Dagger {
                learner,
                p_obstacle,
                shipped_every,
                beta,
                view_radius_m,
            } => self.dagger(learner, *p_obstacle, *shipped_every, *beta, *view_radius_m)?,
        };
        if let Some(dir) = self.out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        if self.progress {
            write_and_report(&self.out, &collected, &header, figure)?;
        } else {
            crate::dataset::write_dataset(&self.out, &collected.rows, &header)
                .map_err(|e| format!("{}: {e}", self.out.display()))?;
        }
        Ok(header)
    }

    fn fly<F>(&self, count: usize, fly: F) -> Result<Collected, String>
    where
        F: Fn(usize) -> Result<EpisodeRows, String> + Sync,
    {
        collect_parallel(count, self.threads, self.progress, fly)
    }

    fn search(&self, noise: f32) -> Result<(Collected, DatasetHeader, &'static str), String> {
        let shipped = self.shipped(&["case1-empty.yaml", "case1-one-obstacle.yaml"])?;
        let eps = self.draw(&shipped, 5, 0.5);
        let sigmas = [noise; 3];
        let collected = self.fly(eps.len(), |i| {
            let (summary, buf) =
                collect_episode(&eps[i], sigmas, SEARCH_TIME_LIMIT_S).map_err(|e| e.to_string())?;
            let area = summary.rooms.first().map_or(0.0, |r| r.area_pct);
            Ok((area, summary.collisions, buf))
        })?;
        let header = collected.header(
            Label::Action.dataset_format(),
            self.seed,
            sigmas,
            "scripted-search".into(),
            self.command.clone(),
        );
        Ok((collected, header, "mean area"))
    }

    fn search_obstacle(
        &self,
        noise: f32,
        p_obstacle: f64,
        shipped_every: usize,
        label: Label,
    ) -> Result<(Collected, DatasetHeader, &'static str), String> {
        let shipped = self.shipped(&["case1-one-obstacle.yaml"])?;
        let expert = SearchExpert::Scripted;
        let name = "scripted-search".to_string();
        self.labelled_search(
            &shipped,
            noise,
            p_obstacle,
            shipped_every,
            label,
            expert,
            name,
        )
    }

    fn search_lanes(
        &self,
        noise: f32,
        p_obstacle: f64,
        shipped_every: usize,
        label: Label,
        expert: SearchExpert,
    ) -> Result<(Collected, DatasetHeader, &'static str), String> {
        let shipped = self.shipped(&["case1-empty.yaml", "case1-one-obstacle.yaml"])?;
        let name = format!("{}, {} labels", expert.name(), label.as_str());
        self.labelled_search(
            &shipped,
            noise,
            p_obstacle,
            shipped_every,
            label,
            expert,
            name,
        )
    }

    /// DART of a search expert (noise on its actions) in the collection's rooms, every
    /// `shipped_every`-th episode in one of `shipped`; rows labelled by `label`.
    #[allow(clippy::too_many_arguments)]
    fn labelled_search(
        &self,
        shipped: &[Map],
        noise: f32,
        p_obstacle: f64,
        shipped_every: usize,
        label: Label,
        expert: SearchExpert,
        expert_name: String,
    ) -> Result<(Collected, DatasetHeader, &'static str), String> {
        let eps = self.draw(shipped, shipped_every, p_obstacle);
        let sigmas = [noise; 3];
        let collected = self.fly(eps.len(), |i| {
            let ep = &eps[i];
            let (summary, buf) = collect_labelled_with(
                &ep.map,
                ep.start,
                Goal::SearchAll,
                ep.noisy_pose,
                ep.seed,
                sigmas,
                SEARCH_TIME_LIMIT_S,
                label,
                expert,
            )
            .map_err(|e| e.to_string())?;
            let area = summary.rooms.first().map_or(0.0, |r| r.area_pct);
            Ok((area, summary.collisions, buf))
        })?;
        let header = collected.header(
            label.dataset_format(),
            self.seed,
            sigmas,
            expert_name,
            self.command.clone(),
        );
        Ok((collected, header, "mean area"))
    }

    fn transit(
        &self,
        noise: f32,
        map_path: &Path,
        label: Label,
    ) -> Result<(Collected, DatasetHeader, &'static str), String> {
        if self.rooms == RoomSet::Generated {
            // A generated building of the training block an episode, with the scripted
            // transit at its default safe distance (the one that flies 1 m doors).
            let eps = draw_generated_transit_episodes(self.seed, self.episodes, START_CLEARANCE_M);
            let d_safe_m = scoutflow_local_planner::scripted::TRANSIT_D_SAFE_M;
            let expert = format!("scripted-transit(d_safe {d_safe_m} m), generated buildings");
            return self.fly_transits(&eps, noise, label, d_safe_m, expert);
        }
        let map = load_map(map_path).map_err(|e| e.to_string())?;
        let eps = draw_transit_episodes(&map, self.seed, self.episodes, START_CLEARANCE_M);
        if eps.is_empty() {
            return Err(format!(
                "{}: no transit episode could be drawn (a transit needs two rooms and starts {START_CLEARANCE_M} m clear)",
                map_path.display()
            ));
        }
        let expert = "scripted-transit".to_string();
        self.fly_transits(&eps, noise, label, DART_TRANSIT_EXPERT_D_SAFE_M, expert)
    }

    /// Flies the transit episodes with the scripted transit keeping `d_safe_m` (DART: noise on
    /// its actions); an episode's figure is 100 when it reached its target room, else 0.
    fn fly_transits(
        &self,
        eps: &[TransitEpisode],
        noise: f32,
        label: Label,
        d_safe_m: f64,
        expert: String,
    ) -> Result<(Collected, DatasetHeader, &'static str), String> {
        let sigmas = [noise; 3];
        let collected = self.fly(eps.len(), |i| {
            let ep = &eps[i];
            let (summary, buf) = collect_transit_labelled(
                &ep.map,
                ep.start,
                ep.to,
                ep.noisy_pose,
                ep.seed,
                sigmas,
                TRANSIT_TIME_LIMIT_S,
                label,
                d_safe_m,
            )
            .map_err(|e| e.to_string())?;
            let reached = if summary.completed { 100.0 } else { 0.0 };
            Ok((reached, summary.collisions, buf))
        })?;
        let header = collected.header(
            label.dataset_format(),
            self.seed,
            sigmas,
            expert,
            self.command.clone(),
        );
        Ok((collected, header, "reached"))
    }

    fn cover(&self) -> Result<(Collected, DatasetHeader, &'static str), String> {
        let Kind::Cover {
            noise,
            p_obstacle,
            shipped_every,
            view_radius_m,
            source,
            params,
            learner,
            beta,
        } = &self.kind
        else {
            return Err("not a cover collection".into());
        };
        let (p_obstacle, view_radius_m, source, params) =
            (*p_obstacle, *view_radius_m, *source, *params);
        let beta = beta.unwrap_or(0.0);
        // Loaded once (its sidecar and shapes checked here), then cloned per episode.
        let learner = learner.as_deref().map(Learner::load).transpose()?;
        let names: &[&str] = if p_obstacle > 0.0 {
            &["case1-empty.yaml", "case1-one-obstacle.yaml"]
        } else {
            &["case1-empty.yaml"]
        };
        let shipped = self.shipped(names)?;
        let eps = self.draw(&shipped, *shipped_every, p_obstacle);
        let sigmas = [noise.unwrap_or(0.0); 3];
        let collected = self.fly(eps.len(), |i| {
            let ep = &eps[i];
            let mut cfg = episode_config(
                &ep.map,
                ep.start,
                Goal::SearchAll,
                ep.noisy_pose,
                ep.seed,
                SEARCH_TIME_LIMIT_S,
            );
            cfg.world.view_radius_m = view_radius_m;
            let view = Arc::new(Mutex::new(CoverView::default()));
            let expert = CoverSearch::with_params(
                cfg.limits,
                CoverParams {
                    view_radius_m,
                    ..params
                },
                view.clone(),
            );
            let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
            let search: Box<dyn LocalPolicy> = match &learner {
                None => Box::new(
                    TargetRecorder::new(
                        expert,
                        cfg.limits,
                        buffer.clone(),
                        ActionNoise {
                            sigma: sigmas,
                            seed: ep.seed ^ 0xDA27_0000_0000_0001,
                        },
                    )
                    .with_goal(),
                ),
                Some(l) => Box::new(
                    DaggerRecorder::new(
                        Box::new(l.clone()),
                        Box::new(expert),
                        cfg.limits,
                        buffer.clone(),
                        beta,
                        ep.seed ^ 0xDA66_0000_0000_0003,
                    )
                    .with_goal(),
                ),
            };
            let lp = LocalPlanner::new(
                cfg.limits,
                search,
                Box::new(ScriptedTransit::new(cfg.limits)),
            );
            let s = run_mission_watched(&cfg, lp, "dart-cover", None, &mut |w| {
                watch(&view, source, w)
            })
            .map_err(|e| e.to_string())?;
            let buf = match buffer.lock() {
                Ok(mut b) => std::mem::take(&mut *b),
                Err(p) => std::mem::take(&mut *p.into_inner()),
            };
            let area = s.rooms.first().map_or(0.0, |r| r.area_pct);
            Ok((area, s.collisions, buf))
        })?;
        let expert = format!(
            "cover-search(r={view_radius_m}, {}, wall {} m, d_safe {} m{}), goal labels{}",
            source.as_str(),
            params.wall_m,
            params.d_safe_m,
            if params.aim_clear_m > 0.0 {
                format!(
                    ", aims {} m clear, lag {} s, passes {} m clear",
                    params.aim_clear_m, params.lag_s, params.pass_clear_m
                )
            } else {
                String::new()
            },
            match &learner {
                None => String::new(),
                Some(_) => format!(" (dagger: learner flies, beta {beta})"),
            }
        );
        let header = collected.header(
            Label::Goal.dataset_format(),
            self.seed,
            if learner.is_some() { [0.0; 3] } else { sigmas },
            expert,
            self.command.clone(),
        );
        Ok((collected, header, "mean area"))
    }

    fn dagger(
        &self,
        learner: &Path,
        p_obstacle: f64,
        shipped_every: usize,
        beta: f64,
        view_radius: Option<f64>,
    ) -> Result<(Collected, DatasetHeader, &'static str), String> {
        // Loaded once: a policy file is checked here (its sidecar, its shapes), then cloned.
        let learner = Learner::load(learner)?;
        let names: &[&str] = if view_radius.is_some() {
            &["case1-empty.yaml", "case1-one-obstacle.yaml"]
        } else {
            &["case1-one-obstacle.yaml"]
        };
        let shipped = self.shipped(names)?;
        let eps = self.draw(&shipped, shipped_every, p_obstacle);
        let collected = self.fly(eps.len(), |i| {
            let ep = &eps[i];
            let mut cfg = episode_config(
                &ep.map,
                ep.start,
                Goal::SearchAll,
                ep.noisy_pose,
                ep.seed,
                SEARCH_TIME_LIMIT_S,
            );
            if let Some(r) = view_radius {
                cfg.world.view_radius_m = r;
            }
            let expert: Box<dyn LocalPolicy> = match view_radius {
                Some(r) => Box::new(LaneSearch::new(cfg.limits, r)),
                None => Box::new(ScriptedSearch::new(cfg.limits)),
            };
            let buffer = Arc::new(Mutex::new(RecordBuffer::default()));
            let policy = DaggerRecorder::new(
                Box::new(learner.clone()),
                expert,
                cfg.limits,
                buffer.clone(),
                beta,
                ep.seed ^ 0xDA66_0000_0000_0003,
            );
            // The lane search's rows carry its goal, not where its clipped step leads.
            let policy = if view_radius.is_some() {
                policy.with_goal()
            } else {
                policy
            };
            let lp = LocalPlanner::new(
                cfg.limits,
                Box::new(policy),
                Box::new(ScriptedTransit::new(cfg.limits)),
            );
            let s = run_mission_with(&cfg, lp, "dagger", None).map_err(|e| e.to_string())?;
            let buf = match buffer.lock() {
                Ok(mut b) => std::mem::take(&mut *b),
                Err(p) => std::mem::take(&mut *p.into_inner()),
            };
            let area = s.rooms.first().map_or(0.0, |r| r.area_pct);
            Ok((area, s.collisions, buf))
        })?;
        let header = collected.header(
            Label::Target.dataset_format(),
            self.seed,
            [0.0; 3],
            match view_radius {
                Some(r) => format!("lane-search(r={r}), goal labels (dagger: learner flies)"),
                None => "scripted-search (dagger: learner flies)".into(),
            },
            self.command.clone(),
        );
        Ok((collected, header, "mean area with the learner flying"))
    }
}
