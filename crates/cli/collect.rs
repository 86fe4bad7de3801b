//! `scoutflow collect KIND`: an imitation data set (`scoutflow_imitation::collect`), the six
//! kinds that the `dart_collect*` examples made, with named flags.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand, ValueEnum};
use scoutflow_imitation::collect::{Collection, Kind};
use scoutflow_imitation::cover::{CoverParams, CoverSource};
use scoutflow_imitation::dataset::{Label, RoomSet};

/// Collect an imitation data set: PREFIX.bin (rows of little-endian f32: the observation, then
/// the label's 3 values) and PREFIX.json (counts, seed, noise, expert, figures, wall time, the
/// command, the rows of each episode). One seed gives the same bytes whatever --threads.
#[derive(Args, Debug)]
pub struct CollectArgs {
    #[command(subcommand)]
    kind: KindCmd,
}

/// What every kind takes.
#[derive(Args, Debug)]
struct Common {
    /// Where to write: PREFIX.bin and PREFIX.json (missing folders are made).
    #[arg(long, value_name = "PREFIX")]
    out: PathBuf,
    /// Episodes to fly (one mission each: 180 s of search, 120 s of transit).
    #[arg(long, default_value_t = 400)]
    episodes: usize,
    /// Worker threads (the rows do not depend on it).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// The folder that holds case1-empty.yaml and case1-one-obstacle.yaml, the shipped rooms
    /// the search kinds mix in.
    #[arg(long, value_name = "DIR", default_value = "maps")]
    maps: PathBuf,
    /// No progress line and no report on stderr.
    #[arg(long)]
    quiet: bool,
    /// Where the episodes fly. The search kinds: `boxes` (a 4-10 m rectangle, a box in it with
    /// probability --p-obstacle) or `generated` (`scoutflow map generate --kind room` rooms of
    /// the training block: 3-10 m, 0-4 obstacles of five shapes; --p-obstacle plays no part).
    /// transit: `boxes` flies --map; `generated` a generated building of the training block an
    /// episode (house, office, hall or warehouse, 3-6 rooms, doors 1.0-2.0 m), with the scripted
    /// transit at its default safe distance.
    #[arg(long, value_enum, default_value_t = RoomsArg::Boxes)]
    rooms: RoomsArg,
}

/// `--rooms`.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum RoomsArg {
    /// Rectangles with at most one box.
    Boxes,
    /// The map generator's single rooms (training block).
    Generated,
}

/// What a row's last 3 values are.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum LabelArg {
    /// The expert's clean action (format scoutflow-dart/1).
    Action,
    /// The setpoint the expert's clean action leads to (scoutflow-dart-target/1).
    Target,
    /// The expert's own goal setpoint (scoutflow-dart-target/1; the lane search's).
    Goal,
}

impl From<LabelArg> for Label {
    fn from(l: LabelArg) -> Self {
        match l {
            LabelArg::Action => Label::Action,
            LabelArg::Target => Label::Target,
            LabelArg::Goal => Label::Goal,
        }
    }
}

/// What the coverage teacher reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum SourceArg {
    /// The true pose and the true coverage.
    Truth,
    /// The pose estimate and the map manager's belief.
    Belief,
    /// The true pose and the belief (the cells the learner's sector distances show).
    BeliefMap,
}

/// Which way the lane search's lanes run.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum AxisArg {
    /// Along the wall nearest at the start.
    Nearest,
    /// Always along the body's 135 / 315 degree diagonal.
    Fixed,
}

#[derive(Subcommand, Debug)]
enum KindCmd {
    /// DART of the scripted search: the expert flies with noise on its actions, every step is
    /// labelled with its clean action. Random single rooms (sides 4-10 m, a box in half of
    /// them) and, every fifth episode, maps/case1-empty.yaml and case1-one-obstacle.yaml in
    /// turn; pose noise on every second episode. Makes policies/search-iris-dart.
    ///
    ///   scoutflow collect search --out target/dart/search-iris-dart --episodes 1500 --seed 0 --noise 0.08 --threads 2
    #[command(verbatim_doc_comment, allow_negative_numbers = true)]
    Search(SearchArgs),
    /// DART of the scripted search with one-obstacle rooms weighted up: a random room holds
    /// the box with probability --p-obstacle, every --shipped-every-th episode is
    /// maps/case1-one-obstacle.yaml. Made the data of search-iris-dart-obstacle (retired in
    /// issue 20; its configs are in git history).
    ///
    ///   scoutflow collect search-obstacle --out /tmp/dart/tgt-s1 --episodes 1200 --seed 1 --noise 0.06 --threads 2 --p-obstacle 0.85 --shipped-every 3 --label target
    #[command(verbatim_doc_comment, allow_negative_numbers = true)]
    SearchObstacle(SearchObstacleArgs),
    /// DART of the lane search (a boustrophedon spaced for the camera), camera and lanes at
    /// --view-radius: for small cameras. Random rooms and both case 1 rooms. Makes
    /// search-iris-lanes (retired in issue 20).
    ///
    ///   scoutflow collect search-lanes --out /tmp/dart/lanes10-s1 --episodes 600 --seed 1 --noise 0.06 --threads 2 --p-obstacle 0.5 --shipped-every 1 --label goal --view-radius 0.5
    #[command(verbatim_doc_comment, allow_negative_numbers = true)]
    SearchLanes(SearchLanesArgs),
    /// DART of the scripted transit: in one map (--map), from a random start room to another
    /// room, starts 0.6 m clear, 120 s, pose noise on every second episode; 48-value transit
    /// observations. Makes policies/transit-dart.
    ///
    ///   scoutflow collect transit --out target/dart/transit-dart-s2 --episodes 1500 --seed 2 --noise 0.06 --threads 1
    #[command(verbatim_doc_comment, allow_negative_numbers = true)]
    Transit(TransitArgs),
    /// The privileged coverage teacher (a stateless boustrophedon that reads the true pose and
    /// the true coverage or the belief: --source), goal labels. Without --learner it is DART
    /// (the teacher flies with --noise); with --learner it is a DAgger round (the learner
    /// flies, the teacher labels every step and flies a share --beta of them). Makes
    /// policies/search-iris-cover and search-iris-cover-obstacle (their chains in
    /// policies/configs/).
    ///
    ///   scoutflow collect cover --out /tmp/dart/cv-s1 --episodes 600 --seed 1 --noise 0.06 --threads 2 --p-obstacle 0 --shipped-every 2 --view-radius 0.5 --source belief-map --wall 0.55 --end-wall 0.55 --d-safe 0.45
    ///   scoutflow collect cover --out /tmp/dart/co-r1 --episodes 600 --seed 101 --threads 2 --p-obstacle 0.85 --shipped-every 2 --view-radius 1.0 --source belief-map --learner R0/search-iris-cover-obstacle.onnx --beta 0.5
    #[command(verbatim_doc_comment, allow_negative_numbers = true)]
    Cover(CoverArgs),
    /// A DAgger round of the scripted search: the learner (--learner: the MLP weights JSON of
    /// `python -m scoutflow.imitate ... --weights`, or a policy file X.onnx, recurrent too)
    /// flies, the expert labels every step with its target setpoint and flies a share --beta
    /// of them. Rooms as search-obstacle. With --view-radius the expert is the lane search at
    /// that radius (goal labels; both case 1 rooms). Makes the DAgger data of
    /// search-iris-dart-obstacle (retired in issue 20).
    ///
    ///   scoutflow collect dagger --learner /tmp/dart/c2/w.json --out /tmp/dart/b05-r1 --episodes 1000 --seed 100 --threads 2 --p-obstacle 0.85 --shipped-every 3 --beta 0.5
    #[command(verbatim_doc_comment, allow_negative_numbers = true)]
    Dagger(DaggerArgs),
}

#[derive(Args, Debug)]
struct SearchArgs {
    #[command(flatten)]
    common: Common,
    /// Seed of the episode draw (a tuning seed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Action noise: sigma of N(0, sigma) on each action component (m/s, rad/s).
    #[arg(long, default_value_t = 0.08)]
    noise: f32,
}

#[derive(Args, Debug)]
struct SearchObstacleArgs {
    #[command(flatten)]
    common: Common,
    /// Seed of the episode draw (a tuning seed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Action noise: sigma of N(0, sigma) on each action component.
    #[arg(long, default_value_t = 0.08)]
    noise: f32,
    /// Probability that a random room holds a box (a room too small for the drawn box stays
    /// empty).
    #[arg(long, default_value_t = 0.85)]
    p_obstacle: f64,
    /// Every this many episodes, maps/case1-one-obstacle.yaml (0: never; 1: every episode).
    #[arg(long, default_value_t = 3)]
    shipped_every: usize,
    /// The label: action or target.
    #[arg(long, value_enum, default_value_t = LabelArg::Action)]
    label: LabelArg,
}

#[derive(Args, Debug)]
struct SearchLanesArgs {
    #[command(flatten)]
    common: Common,
    /// Seed of the episode draw (a tuning seed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Action noise: sigma of N(0, sigma) on each action component.
    #[arg(long, default_value_t = 0.08)]
    noise: f32,
    /// Probability that a random room holds a box.
    #[arg(long, default_value_t = 0.5)]
    p_obstacle: f64,
    /// Every this many episodes, case1-empty and case1-one-obstacle in turn (0: never).
    #[arg(long, default_value_t = 2)]
    shipped_every: usize,
    /// The label: action, target or goal.
    #[arg(long, value_enum, default_value_t = LabelArg::Action)]
    label: LabelArg,
    /// View radius of the camera and the lanes, metres.
    #[arg(long, default_value_t = 0.5)]
    view_radius: f64,
    /// Which way the lanes run.
    #[arg(long, value_enum, default_value_t = AxisArg::Nearest)]
    axis: AxisArg,
}

#[derive(Args, Debug)]
struct TransitArgs {
    #[command(flatten)]
    common: Common,
    /// Seed of the episode draw (a tuning seed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Action noise: sigma of N(0, sigma) on each action component.
    #[arg(long, default_value_t = 0.08)]
    noise: f32,
    /// The map the transits fly in (at least two rooms).
    #[arg(long, default_value = "maps/case2-transit.yaml")]
    map: PathBuf,
    /// The label: action or target.
    #[arg(long, value_enum, default_value_t = LabelArg::Action)]
    label: LabelArg,
}

#[derive(Args, Debug)]
struct CoverArgs {
    #[command(flatten)]
    common: Common,
    /// Seed of the episode draw (a tuning seed).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Action noise of DART: sigma on each action component [default: 0.06; none with
    /// --learner, which flies without noise].
    #[arg(long)]
    noise: Option<f32>,
    /// Probability that a random room holds a box.
    #[arg(long, default_value_t = 0.0)]
    p_obstacle: f64,
    /// Every this many episodes a case 1 room (only case1-empty when --p-obstacle is 0; 0:
    /// never).
    #[arg(long, default_value_t = 2)]
    shipped_every: usize,
    /// View radius of the camera and the teacher, metres.
    #[arg(long, default_value_t = 0.5)]
    view_radius: f64,
    /// What the teacher reads.
    #[arg(long, value_enum, default_value_t = SourceArg::Truth)]
    source: SourceArg,
    /// A DAgger round: the learner that flies (its policy file X.onnx, or an MLP weights JSON).
    #[arg(long, value_name = "FILE")]
    learner: Option<PathBuf>,
    /// With --learner: the probability a step that the teacher flies instead [default: 0].
    #[arg(long)]
    beta: Option<f64>,
    /// The teacher's least distance from a lane to a side wall, metres [default: 0.6].
    #[arg(long, value_name = "M")]
    wall: Option<f64>,
    /// How near a lane's end comes to the wall ahead, metres [default: 0.6].
    #[arg(long, value_name = "M")]
    end_wall: Option<f64>,
    /// The teacher's hazard avoidance safe distance, metres [default: 0.5].
    #[arg(long, value_name = "M")]
    d_safe: Option<f64>,
    /// The braking the teacher assumes, m/s^2 [default: 0.5].
    #[arg(long, value_name = "MPS2")]
    brake: Option<f64>,
    /// The least clearance from every obstacle of a point the teacher flies to, metres (a
    /// lane point against furniture moves across the lane, or the cell is left alone)
    /// [default: no check, the teacher of the policies before issue 20].
    #[arg(long, value_name = "M")]
    aim_clear: Option<f64>,
    /// How far the teacher takes the velocity to lag its setpoint, seconds (braking and the
    /// avoidance count the distance flown meanwhile; a learner whose graph steps toward its
    /// goal at a step gain below 1 lags more than the teacher) [default: 0.4].
    #[arg(long, value_name = "S")]
    lag: Option<f64>,
    /// How far from every obstacle the teacher's straight line to its target keeps before it
    /// detours round the obstacle instead, metres [default: 0.4, the body radius and 0.1 m].
    #[arg(long, value_name = "M")]
    pass_clear: Option<f64>,
}

#[derive(Args, Debug)]
struct DaggerArgs {
    #[command(flatten)]
    common: Common,
    /// The learner that flies: an MLP weights JSON (imitate --weights) or a policy file X.onnx.
    #[arg(long, value_name = "FILE")]
    learner: PathBuf,
    /// Seed of the episode draw (a tuning seed).
    #[arg(long, default_value_t = 100)]
    seed: u64,
    /// Probability that a random room holds a box.
    #[arg(long, default_value_t = 0.85)]
    p_obstacle: f64,
    /// Every this many episodes the shipped room(s) (0: never).
    #[arg(long, default_value_t = 3)]
    shipped_every: usize,
    /// Probability a step that the expert flies instead of the learner.
    #[arg(long, default_value_t = 0.0)]
    beta: f64,
    /// The lane search at this view radius (camera too) labels, instead of the scripted search.
    #[arg(long, value_name = "M")]
    view_radius: Option<f64>,
}

fn collection(common: &Common, seed: u64, kind: Kind) -> Collection {
    let args: Vec<String> = std::env::args().skip(1).collect();
    Collection {
        out: common.out.clone(),
        episodes: common.episodes,
        seed,
        threads: common.threads,
        maps_dir: common.maps.clone(),
        command: format!("scoutflow {}", args.join(" ")),
        progress: !common.quiet,
        rooms: match common.rooms {
            RoomsArg::Boxes => RoomSet::Boxes,
            RoomsArg::Generated => RoomSet::Generated,
        },
        kind,
    }
}

/// The collection a command line asks for.
fn plan(args: &CollectArgs) -> Collection {
    match &args.kind {
        KindCmd::Search(a) => collection(&a.common, a.seed, Kind::Search { noise: a.noise }),
        KindCmd::SearchObstacle(a) => collection(
            &a.common,
            a.seed,
            Kind::SearchObstacle {
                noise: a.noise,
                p_obstacle: a.p_obstacle,
                shipped_every: a.shipped_every,
                label: a.label.into(),
            },
        ),
        KindCmd::SearchLanes(a) => collection(
            &a.common,
            a.seed,
            Kind::SearchLanes {
                noise: a.noise,
                p_obstacle: a.p_obstacle,
                shipped_every: a.shipped_every,
                label: a.label.into(),
                view_radius_m: a.view_radius,
                fixed_axis: matches!(a.axis, AxisArg::Fixed),
            },
        ),
        KindCmd::Transit(a) => collection(
            &a.common,
            a.seed,
            Kind::Transit {
                noise: a.noise,
                map: a.map.clone(),
                label: a.label.into(),
            },
        ),
        KindCmd::Cover(a) => {
            // The teacher's defaults are those of a 0.5 m camera whatever --view-radius (the
            // radius itself is replaced), as the data sets of record were made.
            let mut params = CoverParams::for_view_radius(0.5);
            for (field, v) in [
                (&mut params.wall_m, a.wall),
                (&mut params.end_wall_m, a.end_wall),
                (&mut params.d_safe_m, a.d_safe),
                (&mut params.brake_mps2, a.brake),
                (&mut params.aim_clear_m, a.aim_clear),
                (&mut params.lag_s, a.lag),
                (&mut params.pass_clear_m, a.pass_clear),
            ] {
                if let Some(v) = v {
                    *field = v;
                }
            }
            let noise = match (&a.learner, a.noise) {
                (None, None) => Some(0.06),
                (_, n) => n,
            };
            collection(
                &a.common,
                a.seed,
                Kind::Cover {
                    noise,
                    p_obstacle: a.p_obstacle,
                    shipped_every: a.shipped_every,
                    view_radius_m: a.view_radius,
                    source: match a.source {
                        SourceArg::Truth => CoverSource::Truth,
                        SourceArg::Belief => CoverSource::Belief,
                        SourceArg::BeliefMap => CoverSource::BeliefMap,
                    },
                    params,
                    learner: a.learner.clone(),
                    beta: a.beta,
                },
            )
        }
        KindCmd::Dagger(a) => collection(
            &a.common,
            a.seed,
            Kind::Dagger {
                learner: a.learner.clone(),
                p_obstacle: a.p_obstacle,
                shipped_every: a.shipped_every,
                beta: a.beta,
                view_radius_m: a.view_radius,
            },
        ),
    }
}

pub fn run(args: &CollectArgs) -> anyhow::Result<ExitCode> {
    let c = plan(args);
    c.run()
        .map_err(|e| anyhow::anyhow!("collect {}: {e}", c.kind.name()))?;
    Ok(ExitCode::SUCCESS)
}
