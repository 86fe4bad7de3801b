//! The `scoutflow` command line: check maps, fly missions, draw them, identify vehicle models.
//!
//! Every subcommand is a thin layer over the library crates; `--help` on each explains it.

mod check_map;
mod collect;
mod eval;
mod eval_cover;
mod graph;
mod identify;
mod launch;
mod logs;
mod map_cmd;
mod policies;
mod record;
mod render;
mod replay;
mod run;
mod sidecars;
mod swarm;
mod topic;
mod train;
mod train_chain;

use clap::{Parser, Subcommand};

/// Scoutflow: one or many UAVs search the rooms of a building.
///
/// A building map (maps/*.yaml) is split into rooms of 0.5 m cells. A global planner picks the
/// next room, a map manager keeps the R-tree of unexplored cells and lays transit paths, a local
/// planner steers a simulated 3DR Iris. Start with:
///
///   scoutflow check-map maps/case3-four-rooms.yaml
///   scoutflow run --map maps/case3-four-rooms.yaml --trace out/run.jsonl
///   scoutflow render --map maps/case3-four-rooms.yaml --trace out/run.jsonl --out out/run.png
#[derive(Parser, Debug)]
#[command(name = "scoutflow", version, about, long_about, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Check map files: print a summary of each, or every problem found (exit status 1).
    ///
    /// For a good map it prints the rooms (kind, size, explorable 0.5 m cells), the room graph
    /// and the start poses. For a bad one it prints every problem, each naming the file, the
    /// element and the reason (maps/README.md, "Errors").
    ///
    /// It also works out whether a vehicle of --body-radius reaches every room from every start
    /// (SPEC.md, "Coverage, completion and doors"). A door narrower than the body diameter plus
    /// twice --margin (1.0 m at the defaults: SPEC.md promises that such a door is flown) is
    /// taken as closed; on what is left, the transit planner of the flight must find a way
    /// into each room that keeps the body radius plus the transit margin (0.1 m) from every
    /// wall and obstacle. A room it cannot reach is named with the door that stops it:
    ///
    ///   maps/x.yaml: door "d3": 0.90 m wide; a vehicle of radius 0.30 m needs 1.00 m, so
    ///   room "r4" cannot be reached from start 0
    ///
    /// and the map is refused (exit status 1), unless --allow-unreachable is given: then the
    /// same words are printed as a warning and the map passes. `scoutflow run`, `launch`,
    /// `swarm` and `eval` make the same check before they fly (for the starts they fly; each
    /// takes --allow-unreachable too).
    ///
    /// Examples:
    ///   scoutflow check-map maps/*.yaml
    ///   scoutflow check-map my-building.yaml --body-radius 0.25
    ///   scoutflow check-map my-building.yaml --allow-unreachable
    #[command(verbatim_doc_comment)]
    CheckMap(check_map::CheckMapArgs),
    /// Work with maps: `map generate` writes a random floor plan (offices, houses, halls, warehouses).
    Map(map_cmd::MapArgs),
    /// Look at a running mission's Zenoh traffic: keys, types, rates, messages decoded.
    ///
    /// Connects to the launcher's router as a Zenoh client and decodes every frame by its
    /// kind byte (every off-board message of Scoutflow). Keys that do not start with
    /// `scoutflow/` are taken under `scoutflow/MISSION/` (--mission, default any).
    ///
    /// Examples:
    ///   scoutflow topic list --connect tcp/127.0.0.1:7447
    ///   scoutflow topic echo uav/0/status --mission demo --count 3
    ///   scoutflow topic hz 'node/map-manager/*' --for 10
    #[command(verbatim_doc_comment)]
    Topic(topic::TopicArgs),
    /// Read a launch's per-node logs: every node merged in time order, or one node's.
    ///
    /// `scoutflow launch` writes each node's stdout and stderr, and each start of it, to
    /// RUN/logs/NODE.log (seconds since the launch began, then `out`, `err` or `launch`), even
    /// with --quiet; the launch names its run folder on its first line.
    ///
    /// Examples:
    ///   scoutflow launch dataflow.yaml --run-dir /tmp/demo
    ///   scoutflow logs /tmp/demo
    ///   scoutflow logs /tmp/demo map-manager --tail 20
    #[command(verbatim_doc_comment)]
    Logs(logs::LogsArgs),
    /// Draw a dataflow graph: mermaid text on stdout, and a PNG with --png.
    ///
    /// Every node in a column of its machine, every edge with its ports, type and transport
    /// (iceoryx2 shared memory inside a vehicle, Zenoh across machines). The file is checked
    /// first, with the messages `launch` would give.
    ///
    /// Examples:
    ///   scoutflow graph dataflow.yaml --png graph.png
    ///   scoutflow graph dataflow.yaml --mermaid docs/graph.mmd
    #[command(verbatim_doc_comment)]
    Graph(graph::GraphArgs),
    /// Fly one whole search mission in process (simulated time, as fast as the machine allows).
    Run(run::RunArgs),
    /// Replay a recording (run --record): each node fed its recorded inputs, outputs compared.
    Replay(replay::ReplayArgs),
    /// Draw the map-management view of a map, or of a run from its trace, as PNG.
    Render(render::RenderArgs),
    /// Identify the approximate model's response table from the iris model's step responses.
    Identify(identify::IdentifyArgs),
    /// Run an evaluation case (case1, case2, case3, global, swarm, or all) on the evaluation seeds, beside the paper's figures.
    Eval(Box<eval::EvalArgs>),
    /// Train a policy from its config (policies/configs/*.toml): ONNX, sidecar, learning curve.
    Train(train::TrainArgs),
    /// Collect an imitation data set (DART or DAgger rows) for the learned local planners.
    ///
    /// An expert flies seeded missions in random single rooms (and the shipped case 1 rooms),
    /// or a learner flies and the expert labels every step; each step's observation and the
    /// expert's label become a row of PREFIX.bin, and PREFIX.json says what made it
    /// (docs/imitation.md). `scoutflow train` (or `python -m scoutflow.imitate`) trains on the
    /// result. The kinds:
    ///
    ///   search           DART of the scripted search (search-iris-dart)
    ///   search-obstacle  the same, one-obstacle rooms weighted up
    ///   search-lanes     DART of the lane search, for small cameras
    ///   transit          DART of the scripted transit (transit-dart; --rooms generated: transit-world)
    ///   cover            the privileged coverage teacher: DART, or DAgger with --learner
    ///                    (search-iris-cover, search-iris-cover-obstacle; --rooms generated:
    ///                    search-iris-world)
    ///   dagger           a DAgger round of the scripted or lane search
    ///
    /// `--rooms generated` flies the map generator's rooms (buildings for transit) of its
    /// training block instead of the 4-10 m box rooms. `scoutflow train CONFIG` runs whole
    /// chains of these.
    ///
    /// One seed gives the same bytes whatever --threads. A progress line (episodes done,
    /// elapsed, time left) goes to stderr. `scoutflow collect KIND --help` gives each kind's
    /// flags and an example, e.g.:
    ///
    ///   scoutflow collect search --out target/dart/search-iris-dart --episodes 1500 --seed 0 --noise 0.08
    ///   scoutflow collect search-obstacle --out /tmp/dart/tgt-s1 --episodes 1200 --seed 1 --noise 0.06 --p-obstacle 0.85 --shipped-every 3 --label target
    ///   scoutflow collect dagger --learner /tmp/dart/c2/w.json --out /tmp/dart/b05-r1 --episodes 1000 --seed 100 --beta 0.5
    #[command(verbatim_doc_comment)]
    Collect(collect::CollectArgs),
    /// Launch a dataflow graph (dataflow.yaml): every node a process, supervised.
    Launch(launch::LaunchArgs),
    /// Follow a mission over the network: vehicles coming and going, per-room progress.
    ///
    /// With --http it also serves a live page, pushed the station's view as it changes
    /// (server-sent events). Anything that changes the mission (the page's Start and Abort,
    /// POST /mission/start and /mission/abort) needs the station's token, sent as
    /// `Authorization: Bearer TOKEN`; without it, or with a wrong one, the answer is 401 and
    /// nothing reaches the vehicles. The token is 128 random bits made at start-up and printed
    /// in the page's URL (http://ADDR/#token=...: open that link; the page keeps the token for
    /// its tab), or the one given with --http-token or SCOUTFLOW_HTTP_TOKEN. The read-only
    /// views (/, /status, /events, /map) are open when ADDR is a loopback address; on any other
    /// address they need the token too (docs/security.md).
    ///
    /// Examples:
    ///   scoutflow ground-station --connect tcp/127.0.0.1:7447
    ///   scoutflow ground-station --connect tcp/10.0.0.5:7447 --mission demo --print-every 5
    ///   scoutflow ground-station --connect tcp/127.0.0.1:7447 \
    ///       --map maps/case3-four-rooms.yaml --vehicles 3 --http 127.0.0.1:8080
    ///   SCOUTFLOW_HTTP_TOKEN=my-script-token-0001 scoutflow ground-station ... --http 127.0.0.1:8080
    ///   curl -X POST -H 'Authorization: Bearer my-script-token-0001' http://127.0.0.1:8080/mission/start
    #[command(verbatim_doc_comment)]
    GroundStation(launch::GroundStationArgs),
    /// Launch a swarm: one simulator process, one process per vehicle, Zenoh between them.
    Swarm(swarm::SwarmArgs),
    /// Run one node of a graph (started by `launch`).
    #[command(hide = true)]
    Node(launch::NodeArgs),
    /// Run one process of a launched swarm (started by `swarm`).
    #[command(hide = true)]
    SwarmNode(swarm::SwarmNodeArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Node processes say what they do (their lines reach the launcher's output); the rest warns.
    let default_filter = match cli.command {
        Command::Node(_) | Command::SwarmNode(_) => "warn,scoutflow_launch=info",
        _ => "warn",
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_filter)),
        )
        .with_writer(std::io::stderr)
        // A failed write (a launched node whose launcher died, its stderr a broken pipe) is
        // dropped: tracing-subscriber's own report of it is an eprintln!, which would panic.
        .log_internal_errors(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .without_time()
        .init();
    let result = match &cli.command {
        Command::CheckMap(args) => check_map::run(args),
        Command::Map(args) => map_cmd::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Train(args) => train::run(args),
        Command::Collect(args) => collect::run(args),
        Command::Graph(args) => graph::run(args),
        Command::Logs(args) => logs::run(args),
        Command::Topic(args) => topic::run(args),
        Command::Run(args) => run::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Render(args) => render::run(args),
        Command::Identify(args) => identify::run(args).map(|()| std::process::ExitCode::SUCCESS),
        Command::Launch(args) => launch::run_launch(args),
        Command::GroundStation(args) => launch::run_ground_station(args),
        Command::Node(args) => launch::run_node_cmd(args),
        Command::Swarm(args) => swarm::run(args),
        Command::SwarmNode(args) => swarm::run_node(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
