//! Every generated map is a valid map: thousands of seeds of every kind, from both seed blocks,
//! with drawn and with given room and start counts, pass the validator (what `scoutflow
//! check-map` runs), and their doors are at least 1.0 m wide.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use scoutflow_mapgen::{GenConfig, HELD_OUT_SEEDS, Kind, generate_map};

fn check(cfg: &GenConfig) -> scoutflow_map::Map {
    let map = generate_map(cfg).unwrap_or_else(|e| panic!("{cfg:?}: {e}"));
    for d in &map.doors {
        let w = (d.to[0] - d.from[0]).hypot(d.to[1] - d.from[1]);
        assert!(w >= 1.0 - 1e-6, "{cfg:?}: door {} {w} m", d.id);
    }
    assert!(!map.starts.is_empty(), "{cfg:?}");
    map
}

#[test]
fn thousands_of_seeds_of_every_kind_give_valid_maps() {
    let n: u64 = std::env::var("SCOUTFLOW_MAPGEN_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let mut maps = 0;
    for kind in Kind::ALL {
        for seed in (0..n).chain(HELD_OUT_SEEDS.start..HELD_OUT_SEEDS.start + n / 2) {
            check(&GenConfig::new(seed, kind));
            maps += 1;
        }
    }
    assert!(maps >= 4000, "{maps}");
}

#[test]
fn room_and_start_counts_are_met_where_the_kind_allows() {
    let mut hit = 0;
    let mut all = 0;
    for kind in [Kind::House, Kind::Office] {
        for k in 3..=12 {
            for seed in 0..20 {
                let cfg = GenConfig::new(seed, kind).with_rooms(k).with_starts(4);
                let map = check(&cfg);
                all += 1;
                hit += usize::from(map.rooms.len() == k);
                assert_eq!(map.starts.len(), 4, "{cfg:?}");
            }
        }
    }
    // Not every count is possible for every draw; nearly all are met.
    assert!(hit * 10 >= all * 9, "{hit} of {all}");
}

#[test]
fn single_rooms_have_sides_of_3_to_10_m() {
    for seed in 0..200 {
        let map = check(&GenConfig::new(seed, Kind::Room));
        assert_eq!(map.rooms.len(), 1);
        let s = map.rooms[0].size();
        assert!(
            (3.0..=10.0).contains(&s[0]) && (3.0..=10.0).contains(&s[1]),
            "{s:?}"
        );
    }
}
