//! The 47-value search observation.

mod common;

use common::{close, room10, room10_box};
use scoutflow_msg::{BodyVelocity, Pose2};
use scoutflow_world::{Exploration, search_observation};

#[test]
fn search_observation_layout() {
    let w = room10();
    let mut e = Exploration::new(&w);
    e.mark_seen(&w, [5.25, 5.25]);
    let vel = BodyVelocity::new(0.4, -0.1, 0.25);
    let obs = search_observation(&w, &e, 0, &Pose2::new(5.25, 5.25, 0.0), &vel, &[]);
    assert_eq!(obs.len(), 47);
    // Hazards clipped at 6 m: ray 0 meets x = 9.95 at 4.7 m; ray 4 (40 degrees) is clipped.
    assert!(close(obs[0], 4.7, 1e-6));
    assert!(close(obs[4], 6.0, 1e-6));
    assert!(close(obs[18], 5.2, 1e-6));
    // 13 cells around (5.25, 5.25) are explored (offsets (a, b) half-cells with a^2 + b^2 <= 4):
    // the nearest unexplored cell in sector 0 is (6.75, 5.25) at 1.5 m; in sector 1, (6.25, 5.75)
    // at body angle 26.6 degrees, sqrt(1.25) m.
    assert!(close(obs[36], 1.5, 1e-6), "{:?}", &obs[36..44]);
    assert!(close(obs[37], 1.25f64.sqrt(), 1e-6), "{}", obs[37]);
    assert!(close(obs[44], 0.4, 1e-7) && close(obs[45], -0.1, 1e-7) && close(obs[46], 0.25, 1e-7));
}

#[test]
fn obstacle_room_observation() {
    let w = room10_box();
    let e = Exploration::new(&w);
    // Facing the box from (2, 5): 2 m to its face x = 4.
    let obs = search_observation(
        &w,
        &e,
        0,
        &Pose2::new(2.0, 5.0, 0.0),
        &BodyVelocity::default(),
        &[],
    );
    assert!(close(obs[0], 2.0, 1e-9));
    // A room index out of range: sectors 0, hazards still real.
    let obs = search_observation(
        &w,
        &e,
        9,
        &Pose2::new(2.0, 5.0, 0.0),
        &BodyVelocity::default(),
        &[],
    );
    assert!(obs[36..44].iter().all(|v| *v == 0.0));
    assert!(close(obs[18], 1.95, 1e-6));
}
