//! `scoutflow collect`'s library side: a small collection is deterministic (the same bytes
//! twice, and on 1 and on 2 threads), and bad settings are refused by name.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use scoutflow_imitation::collect::{Collection, Kind};
use scoutflow_imitation::cover::{CoverParams, CoverSource};
use scoutflow_imitation::dataset::{Label, RoomSet, draw_episodes_in};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn out(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("imitation-collect");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn collection(name: &str, threads: usize, kind: Kind) -> Collection {
    Collection {
        out: out(name),
        episodes: 4,
        seed: 1,
        threads,
        maps_dir: root().join("maps"),
        command: format!("test {name}"),
        progress: false,
        rooms: RoomSet::Boxes,
        kind,
    }
}

/// The data set's bytes and its header without the wall time (the only field that may differ).
fn read(prefix: &Path) -> (Vec<u8>, serde_json::Value) {
    let bin = std::fs::read(prefix.with_extension("bin")).unwrap();
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(prefix.with_extension("json")).unwrap())
            .unwrap();
    json.as_object_mut().unwrap().remove("wall_time_s");
    json.as_object_mut().unwrap().remove("command");
    (bin, json)
}

fn same_bytes_twice_and_on_two_threads(name: &str, kind: Kind) {
    let runs: Vec<_> = [(1, "a"), (1, "b"), (2, "c")]
        .into_iter()
        .map(|(threads, tag)| {
            let c = collection(&format!("{name}-{tag}"), threads, kind.clone());
            let header = c.run().unwrap();
            assert_eq!(header.episodes, 4, "{name}");
            assert!(header.rows > 0, "{name}");
            read(&c.out)
        })
        .collect();
    assert!(runs[0] == runs[1], "{name}: two runs on 1 thread differ");
    assert!(runs[0] == runs[2], "{name}: 1 and 2 threads differ");
    let rows = runs[0].1["rows"].as_u64().unwrap() as usize;
    let obs = runs[0].1["obs_len"].as_u64().unwrap() as usize;
    assert_eq!(runs[0].0.len(), rows * (obs + 3) * 4, "{name}: rows of f32");
}

#[test]
fn search_obstacle_collection_is_deterministic() {
    same_bytes_twice_and_on_two_threads(
        "search-obstacle",
        Kind::SearchObstacle {
            noise: 0.06,
            p_obstacle: 0.85,
            shipped_every: 3,
            label: Label::Target,
        },
    );
}

#[test]
fn cover_dart_and_dagger_collections_are_deterministic() {
    let params = CoverParams::for_view_radius(0.5);
    same_bytes_twice_and_on_two_threads(
        "cover-dart",
        Kind::Cover {
            noise: Some(0.06),
            p_obstacle: 0.0,
            shipped_every: 2,
            view_radius_m: 0.5,
            source: CoverSource::BeliefMap,
            params,
            learner: None,
            beta: None,
        },
    );
    same_bytes_twice_and_on_two_threads(
        "cover-dagger",
        Kind::Cover {
            noise: None,
            p_obstacle: 0.85,
            shipped_every: 2,
            view_radius_m: 1.0,
            source: CoverSource::BeliefMap,
            params,
            learner: Some(root().join("policies/search-iris-cover-obstacle.onnx")),
            beta: Some(0.5),
        },
    );
}

#[test]
fn generated_room_collection_is_deterministic_and_flies_generated_training_rooms() {
    let kind = Kind::Cover {
        noise: Some(0.06),
        p_obstacle: 0.0,
        shipped_every: 0,
        view_radius_m: 1.0,
        source: CoverSource::BeliefMap,
        params: CoverParams::for_view_radius(0.5),
        learner: None,
        beta: None,
    };
    let runs: Vec<_> = [(1, "a"), (2, "b")]
        .into_iter()
        .map(|(threads, tag)| {
            let mut c = collection(&format!("cover-generated-{tag}"), threads, kind.clone());
            c.rooms = RoomSet::Generated;
            c.run().unwrap();
            read(&c.out)
        })
        .collect();
    assert!(runs[0] == runs[1], "1 and 2 threads differ");
    // The rooms are the generator's (named gen-room-SEED), from its training block only, and
    // not the box rooms of the same draw.
    let eps = draw_episodes_in(7, 40, &[], 0, 0.0, RoomSet::Generated);
    let boxes = draw_episodes_in(7, 40, &[], 0, 0.0, RoomSet::Boxes);
    assert_eq!(eps.len(), 40);
    let mut with_obstacles = 0;
    for ep in &eps {
        let seed: u64 = ep
            .map
            .name
            .strip_prefix("gen-room-")
            .unwrap_or_else(|| panic!("{}: not a generated room", ep.map.name))
            .parse()
            .unwrap();
        assert!(scoutflow_mapgen::TRAINING_SEEDS.contains(&seed), "{seed}");
        with_obstacles += usize::from(!ep.map.obstacles.is_empty());
    }
    assert!(
        with_obstacles > 10,
        "{with_obstacles} of 40 rooms with obstacles"
    );
    assert!(boxes.iter().all(|ep| ep.map.name.starts_with("dart-")));
}

#[test]
fn transit_collection_is_deterministic() {
    same_bytes_twice_and_on_two_threads(
        "transit",
        Kind::Transit {
            noise: 0.06,
            map: root().join("maps/case2-transit.yaml"),
            label: Label::Action,
        },
    );
}

#[test]
fn bad_settings_are_refused_by_name() {
    let ok = Kind::Search { noise: 0.08 };
    let refused = |c: Collection, words: &[&str]| {
        let e = c.run().unwrap_err();
        for w in words {
            assert!(e.contains(w), "{e:?} lacks {w:?}");
        }
    };
    let mut c = collection("bad", 1, ok.clone());
    c.episodes = 0;
    refused(c, &["--episodes"]);
    let mut c = collection("bad", 1, ok.clone());
    c.threads = 0;
    refused(c, &["--threads"]);
    refused(
        collection("bad", 1, Kind::Search { noise: f32::NAN }),
        &["--noise"],
    );
    let mut c = collection("bad", 1, ok);
    c.maps_dir = root().join("no-such-folder");
    refused(c, &["case1-empty.yaml", "--maps"]);
    refused(
        collection(
            "bad",
            1,
            Kind::SearchObstacle {
                noise: 0.06,
                p_obstacle: 1.5,
                shipped_every: 3,
                label: Label::Action,
            },
        ),
        &["--p-obstacle", "1.5"],
    );
    refused(
        collection(
            "bad",
            1,
            Kind::Transit {
                noise: 0.06,
                map: root().join("maps/case2-transit.yaml"),
                label: Label::Goal,
            },
        ),
        &["--label goal", "action or target"],
    );
    let cover = |learner: Option<PathBuf>, noise, beta| Kind::Cover {
        noise,
        p_obstacle: 0.0,
        shipped_every: 2,
        view_radius_m: 0.5,
        source: CoverSource::Truth,
        params: CoverParams::for_view_radius(0.5),
        learner,
        beta,
    };
    refused(
        collection("bad", 1, cover(None, Some(0.06), Some(0.5))),
        &["--beta", "--learner"],
    );
    let learner = Some(root().join("policies/search-iris-cover.onnx"));
    refused(
        collection("bad", 1, cover(learner, Some(0.1), None)),
        &["--noise 0.1", "--learner"],
    );
    refused(
        collection(
            "bad",
            1,
            Kind::Dagger {
                learner: root().join("policies/transit-dart.onnx"),
                p_obstacle: 0.85,
                shipped_every: 3,
                beta: 0.0,
                view_radius_m: None,
            },
        ),
        &["transit-dart.onnx", "search policy"],
    );
    refused(
        collection(
            "bad",
            1,
            Kind::Dagger {
                learner: root().join("no-such-weights.json"),
                p_obstacle: 0.85,
                shipped_every: 3,
                beta: 0.0,
                view_radius_m: Some(-1.0),
            },
        ),
        &["--view-radius"],
    );
}

#[test]
fn generated_transit_flies_a_training_building_an_episode() {
    let eps = scoutflow_imitation::dataset::draw_generated_transit_episodes(3, 12, 0.6);
    assert_eq!(eps.len(), 12);
    for (i, ep) in eps.iter().enumerate() {
        let seed: u64 = ep
            .map
            .name
            .rsplit('-')
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{}: not a generated map", ep.map.name));
        assert!(scoutflow_mapgen::TRAINING_SEEDS.contains(&seed), "{seed}");
        assert!(ep.map.rooms.len() >= 2 && ep.to < ep.map.rooms.len());
        assert_eq!(ep.noisy_pose, i % 2 == 1);
    }
    let mut c = collection(
        "transit-generated",
        2,
        Kind::Transit {
            noise: 0.06,
            map: root().join("maps/case2-transit.yaml"),
            label: Label::Target,
        },
    );
    c.rooms = RoomSet::Generated;
    let header = c.run().unwrap();
    assert_eq!(header.episodes, 4);
    assert!(
        header.expert.contains("generated buildings"),
        "{}",
        header.expert
    );
    assert_eq!(header.obs_len, 48);
}
