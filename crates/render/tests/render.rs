//! Pixel checks on decoded PNGs from `render_map` and `render_chart`.

// Test helpers outside `#[test]` functions may panic: a failed helper is a failed test.
#![allow(clippy::expect_used)]

use scoutflow_map::{Map, Obstacle, Room, RoomKind, Wall, WallSource};
use scoutflow_msg::Pose2;
use scoutflow_render::palette::{self, Rgba};
use scoutflow_render::{
    CellMark, CellState, Chart, MARGIN_PX, MapScene, PathMark, RenderError, Series, TITLE_BAND_PX,
    VehicleMark, map_size_px, render_chart, render_map,
};
use tiny_skia::Pixmap;

/// One 10 m x 10 m room with its four boundary walls and a 2 m box obstacle in the middle.
fn room_map() -> Map {
    let c = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
    Map {
        name: "one-room".into(),
        description: String::new(),
        wall_thickness_m: 0.1,
        max_room_size_m: 10.0,
        rooms: vec![Room {
            index: 0,
            id: "r0".into(),
            min: [0.0, 0.0],
            max: [10.0, 10.0],
            kind: RoomKind::OneObstacle,
        }],
        walls: (0..4)
            .map(|k| Wall {
                from: c[k],
                to: c[(k + 1) % 4],
                source: WallSource::RoomEdge(0),
            })
            .collect(),
        obstacles: vec![Obstacle {
            id: "box".into(),
            polygon: vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]],
        }],
        doors: vec![],
        adjacency: vec![vec![]],
        starts: vec![],
    }
}

/// Cells of the room: blocked inside the box, explored left of x = 3, else unexplored.
fn cells() -> Vec<CellMark> {
    let mut out = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            let center = [0.25 + 0.5 * i as f64, 0.25 + 0.5 * j as f64];
            let inside_box = (4.0..6.0).contains(&center[0]) && (4.0..6.0).contains(&center[1]);
            let state = if inside_box {
                CellState::Blocked
            } else if center[0] < 3.0 {
                CellState::Explored
            } else {
                CellState::Unexplored
            };
            out.push(CellMark { center, state });
        }
    }
    out
}

const HAZARD_END: [f64; 2] = [9.0, 3.3];

fn scene(map: &Map, px_per_m: f32) -> MapScene<'_> {
    MapScene {
        map,
        cells: cells(),
        transit_cells: vec![[7.25, 9.25], [7.75, 9.25]],
        vehicles: vec![VehicleMark {
            pose: Pose2::new(2.0, 2.0, 0.0),
            body_radius_m: 0.3,
            view_radius_m: 1.0,
            exploration_ray_ends: vec![[3.25, 2.25]],
            hazard_ray_ends: vec![HAZARD_END, [2.0, 0.0]],
            label: "uav0".into(),
        }],
        paths: vec![PathMark {
            points: vec![[1.0, 1.0], [1.0, 2.0], [f64::NAN, 0.0], [2.0, 2.0]],
            color: 0,
        }],
        title: "one-room: r0 30 % searched".into(),
        px_per_m,
    }
}

/// World point to pixel for the scene above (bounds padded by half a wall, 0.05 m).
fn to_px(p: [f64; 2], s: f64) -> (u32, u32) {
    let x = f64::from(MARGIN_PX) + (p[0] + 0.05) * s;
    let y = f64::from(MARGIN_PX + TITLE_BAND_PX) + (10.05 - p[1]) * s;
    (x as u32, y as u32)
}

fn rgb(pm: &Pixmap, (x, y): (u32, u32)) -> [u8; 3] {
    let c = pm.pixel(x, y).expect("pixel inside picture").demultiply();
    [c.red(), c.green(), c.blue()]
}

fn close(a: [u8; 3], b: Rgba, tol: i32) -> bool {
    (0..3).all(|k| (i32::from(a[k]) - i32::from(b.0[k])).abs() <= tol)
}

fn decode(png: &[u8]) -> Pixmap {
    Pixmap::decode_png(png).expect("valid PNG")
}

#[test]
fn map_pixels_show_cells_walls_rays() {
    let map = room_map();
    let s = 40.0;
    let pm = decode(&render_map(&scene(&map, s as f32)).unwrap());

    let green = rgb(&pm, to_px([8.25, 1.25], s));
    assert!(
        close(green, palette::UNEXPLORED, 2),
        "unexplored cell {green:?}"
    );
    assert!(green[1] > green[0] + 60 && green[1] > green[2] + 60);

    let white = rgb(&pm, to_px([1.25, 6.25], s));
    assert_eq!(white, [255, 255, 255], "explored cell");

    // Blocked cells are not drawn: the obstacle fill shows there.
    let obstacle = rgb(&pm, to_px([5.0, 5.0], s));
    assert!(
        close(obstacle, palette::OBSTACLE, 2),
        "obstacle {obstacle:?}"
    );

    // Right wall at x = 10 and bottom wall at y = 0: dark.
    for p in [[10.0, 7.0], [6.5, 0.0]] {
        let wall = rgb(&pm, to_px(p, s));
        assert!(wall.iter().all(|&c| c < 60), "wall at {p:?}: {wall:?}");
    }

    let transit = rgb(&pm, to_px([7.25, 9.25], s));
    assert!(
        close(transit, palette::TRANSIT, 2),
        "transit cell {transit:?}"
    );

    // Somewhere along the hazard ray (3 m to 6 m out) a pixel is clearly red.
    let red_found = (0..=30).any(|k| {
        let t = 0.4 + 0.02 * f64::from(k);
        let p = [
            2.0 + t * (HAZARD_END[0] - 2.0),
            2.0 + t * (HAZARD_END[1] - 2.0),
        ];
        let (x, y) = to_px(p, s);
        (x - 1..=x + 1).any(|xx| {
            (y - 1..=y + 1).any(|yy| {
                let [r, g, b] = rgb(&pm, (xx, yy));
                r > 180 && g < 90 && b < 90
            })
        })
    });
    assert!(red_found, "no red pixel along the hazard ray");

    // Behind the centre, inside the body disc, the body's grey.
    let body = rgb(&pm, to_px([1.85, 2.0], s));
    assert!(close(body, palette::BODY, 3), "body {body:?}");

    // On the view circle (1 m left of the centre, an explored cell under it): blue dominates.
    let (vx, vy) = to_px([1.0, 2.0], s);
    let blue = (vx - 1..=vx + 1)
        .map(|x| rgb(&pm, (x, vy)))
        .any(|[r, g, b]| b > 200 && r < 120 && g < 160);
    assert!(blue, "view circle not blue");

    // The title band is background except where the title is written.
    let band = rgb(&pm, (pm.width() - 5, 5));
    assert!(close(band, palette::BACKGROUND, 0));
    let title_ink = (MARGIN_PX..MARGIN_PX + 100)
        .flat_map(|x| (MARGIN_PX..MARGIN_PX + TITLE_BAND_PX).map(move |y| (x, y)))
        .filter(|&p| rgb(&pm, p)[0] < 80)
        .count();
    assert!(title_ink > 30, "title has {title_ink} dark pixels");
}

#[test]
fn map_size_follows_scale() {
    let map = room_map();
    for s in [10.0_f32, 20.0, 40.0] {
        let sc = scene(&map, s);
        // 10.1 m (walls included) at s px/m, rounded up, plus the margins and the title band.
        let side = (10.1 * f64::from(s)).ceil() as u32 + 2 * MARGIN_PX;
        assert_eq!(map_size_px(&sc).unwrap(), (side, side + TITLE_BAND_PX));
        let pm = decode(&render_map(&sc).unwrap());
        assert_eq!((pm.width(), pm.height()), (side, side + TITLE_BAND_PX));
    }
    let mut untitled = scene(&map, 20.0);
    untitled.title = String::new();
    assert_eq!(map_size_px(&untitled).unwrap(), (234, 234));
}

#[test]
fn map_bad_sizes_are_refused() {
    let map = room_map();
    for s in [0.0, -5.0, f32::NAN, f32::INFINITY] {
        assert!(
            matches!(render_map(&scene(&map, s)), Err(RenderError::BadSize(0, 0))),
            "{s}"
        );
    }
    // 10.1 m at 1000 px/m is over 8192 px.
    assert!(matches!(
        render_map(&scene(&map, 1000.0)),
        Err(RenderError::BadSize(10132, 10162))
    ));
}

#[test]
fn empty_map_and_odd_vehicles_do_not_panic() {
    let mut map = room_map();
    map.rooms.clear();
    map.walls.clear();
    map.obstacles.clear();
    let mut sc = scene(&map, 30.0);
    sc.vehicles.push(VehicleMark {
        pose: Pose2::new(f64::NAN, 1.0, f64::INFINITY),
        label: String::new(),
        ..VehicleMark::default()
    });
    sc.vehicles.push(VehicleMark {
        pose: Pose2::new(3.0, 3.0, f64::NAN),
        hazard_ray_ends: vec![[f64::INFINITY, 0.0]],
        ..VehicleMark::default()
    });
    let pm = decode(&render_map(&sc).unwrap());
    // Bounds come from the cells (0..10 m) here.
    assert_eq!(pm.width(), 300 + 2 * MARGIN_PX);

    sc.cells.clear();
    sc.transit_cells.clear();
    sc.vehicles.clear();
    let pm = decode(&render_map(&sc).unwrap());
    assert_eq!(pm.width(), 30 + 2 * MARGIN_PX, "1 m square fallback");
}

#[test]
fn map_rendering_is_deterministic() {
    let map = room_map();
    let a = render_map(&scene(&map, 25.0)).unwrap();
    let b = render_map(&scene(&map, 25.0)).unwrap();
    assert_eq!(a, b);
    assert_eq!(&a[1..4], b"PNG");
}

fn two_series_chart() -> Chart {
    Chart {
        title: "Step response, body x".into(),
        x_label: "time (s)".into(),
        y_label: "velocity (m/s)".into(),
        series: vec![
            Series {
                label: "measured".into(),
                points: (0..=50)
                    .map(|i| {
                        let t = 0.1 * f64::from(i);
                        [t, 0.5 * (1.0 - (-2.0 * t).exp())]
                    })
                    .collect(),
                dashed: false,
            },
            Series {
                label: "setpoint".into(),
                points: vec![[0.0, 0.5], [5.0, 0.5]],
                dashed: true,
            },
        ],
        size_px: (480, 320),
    }
}

fn count_near(pm: &Pixmap, c: Rgba, tol: i32) -> usize {
    (0..pm.height())
        .flat_map(|y| (0..pm.width()).map(move |x| (x, y)))
        .filter(|&p| close(rgb(pm, p), c, tol))
        .count()
}

#[test]
fn chart_draws_both_series_in_palette_colours() {
    let pm = decode(&render_chart(&two_series_chart()).unwrap());
    assert_eq!((pm.width(), pm.height()), (480, 320));
    let first = count_near(&pm, palette::series_color(0), 12);
    let second = count_near(&pm, palette::series_color(1), 12);
    assert!(first > 200, "series 0: {first} pixels");
    assert!(second > 100, "series 1: {second} pixels");
    // Corners stay paper white.
    assert_eq!(rgb(&pm, (1, 1)), [255, 255, 255]);
    assert_eq!(rgb(&pm, (478, 318)), [255, 255, 255]);
}

#[test]
fn dashed_series_has_gaps() {
    let chart = Chart {
        series: vec![Series {
            label: String::new(),
            points: vec![[0.0, 1.0], [10.0, 1.0]],
            dashed: true,
        }],
        size_px: (400, 200),
        ..Chart::default()
    };
    let pm = decode(&render_chart(&chart).unwrap());
    let c = palette::series_color(0);
    let best_row = (0..pm.height())
        .max_by_key(|&y| {
            (0..pm.width())
                .filter(|&x| close(rgb(&pm, (x, y)), c, 12))
                .count()
        })
        .unwrap();
    let mut runs = 0;
    let mut inside = false;
    for x in 0..pm.width() {
        let on = close(rgb(&pm, (x, best_row)), c, 12);
        if on && !inside {
            runs += 1;
        }
        inside = on;
    }
    // Plot about 330 px wide, dashes 7 on 4 off: about 30 dashes.
    assert!(runs > 20, "{runs} dashes");
}

#[test]
fn chart_degenerate_input_does_not_panic() {
    let mut chart = two_series_chart();
    chart.series.push(Series::default());
    chart.series.push(Series {
        label: "lone point".into(),
        points: vec![[2.0, 0.3]],
        dashed: false,
    });
    chart.series.push(Series {
        label: "with holes".into(),
        points: vec![
            [0.0, f64::NAN],
            [1.0, 0.1],
            [f64::INFINITY, 0.2],
            [3.0, 0.4],
        ],
        dashed: false,
    });
    let pm = decode(&render_chart(&chart).unwrap());
    assert!(
        count_near(&pm, palette::series_color(3), 12) > 5,
        "lone point dot"
    );

    for size in [(30, 20), (1, 1), (8192, 1)] {
        let empty = Chart {
            title: "empty".into(),
            size_px: size,
            ..Chart::default()
        };
        let pm = decode(&render_chart(&empty).unwrap());
        assert_eq!((pm.width(), pm.height()), size);
    }
    let all_nan = Chart {
        series: vec![Series {
            label: "nan".into(),
            points: vec![[f64::NAN, f64::NAN]; 3],
            dashed: true,
        }],
        size_px: (200, 150),
        ..Chart::default()
    };
    assert!(render_chart(&all_nan).is_ok());
}

#[test]
fn chart_bad_sizes_are_refused() {
    for size in [(0, 100), (100, 0), (8193, 100), (100, 100_000)] {
        let chart = Chart {
            size_px: size,
            ..two_series_chart()
        };
        assert!(
            matches!(render_chart(&chart), Err(RenderError::BadSize(w, h)) if (w, h) == size),
            "{size:?}"
        );
    }
}

#[test]
fn chart_rendering_is_deterministic() {
    let a = render_chart(&two_series_chart()).unwrap();
    assert_eq!(a, render_chart(&two_series_chart()).unwrap());
}
