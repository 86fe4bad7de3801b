//! Box-and-arrow diagrams: the dataflow graph's nodes in one column per machine, its edges as
//! arrows labelled with what they carry, styled by how they travel (`scoutflow graph`).
//!
//! Layout, kept simple and predictable for graphs of a few dozen nodes: clusters are columns,
//! left to right in the order given; a cluster's nodes are stacked in the order given. An edge
//! to the next node of the same column is a straight arrow down; other edges inside a column run
//! in a lane of their own beside it (downward edges on the right, upward on the left); an edge
//! between columns is a curve from the facing sides. Where several edges meet one side of a
//! box, their ends are spread along it.

use std::collections::HashMap;

use tiny_skia::{LineCap, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform};

use crate::RenderError;
use crate::draw::{Px, fill_rect, polygon};
use crate::palette::{self, Rgba};
use crate::text::{HAlign, VAlign, draw_text, text_box, text_width};

/// A box-and-arrow diagram.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Diagram {
    /// Title above the picture.
    pub title: String,
    /// The columns, left to right.
    pub clusters: Vec<Cluster>,
    /// The arrows; an edge naming a node that no cluster holds is left out.
    pub edges: Vec<DiagramEdge>,
    /// What each edge style means, drawn under the picture.
    pub legend: Vec<(String, EdgeStyle)>,
}

/// A column of nodes under a title (a machine).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cluster {
    /// The column's title.
    pub title: String,
    /// Its nodes, top to bottom.
    pub nodes: Vec<DiagramNode>,
}

/// One box.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DiagramNode {
    /// The node's id: unique in the diagram, drawn large.
    pub id: String,
    /// A second, smaller line (the node's program).
    pub detail: String,
}

/// One arrow.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagramEdge {
    /// The id of the node it leaves.
    pub from: String,
    /// The id of the node it enters.
    pub to: String,
    /// Its label (what it carries).
    pub label: String,
    /// How it is drawn.
    pub style: EdgeStyle,
}

/// How an arrow is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EdgeStyle {
    /// Colour.
    pub color: Rgba,
    /// Dashed rather than solid.
    pub dashed: bool,
}

const MARGIN: f32 = 24.0;
const TITLE_PX: f32 = 18.0;
const CLUSTER_TITLE_PX: f32 = 14.0;
const ID_PX: f32 = 15.0;
const DETAIL_PX: f32 = 11.0;
const LABEL_PX: f32 = 11.0;
const NODE_H: f32 = 46.0;
const NODE_GAP: f32 = 64.0;
const CLUSTER_PAD: f32 = 16.0;
const LANE_STEP: f32 = 22.0;
const COLUMN_GAP: f32 = 250.0;
const LINE_W: f32 = 2.0;
const HEAD_PX: f32 = 9.0;

/// An edge with the (column, row) of the boxes it leaves and enters.
type Placed<'a> = (&'a DiagramEdge, (usize, usize), (usize, usize));

/// The frame of one node box.
#[derive(Debug, Clone, Copy)]
struct BoxAt {
    cluster: usize,
    row: usize,
    left: f32,
    top: f32,
    width: f32,
}

impl BoxAt {
    fn right(&self) -> f32 {
        self.left + self.width
    }
    fn mid_x(&self) -> f32 {
        self.left + 0.5 * self.width
    }
}

/// Which side of a box an edge end sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Side {
    Left,
    Right,
}

/// How one edge is routed.
#[derive(Debug, Clone, Copy)]
enum Route {
    /// Straight down to the next box of the column.
    Down,
    /// Through a lane beside the column: on `side`, `lane` lanes out.
    Lane { side: Side, lane: usize },
    /// A curve between columns, leaving `from_side` and entering `to_side`.
    Across { from_side: Side, to_side: Side },
}

/// Draws the diagram; returns the PNG bytes.
pub fn render_diagram(diagram: &Diagram) -> Result<Vec<u8>, RenderError> {
    let pixmap = draw_diagram(diagram)?;
    pixmap
        .encode_png()
        .map_err(|e| RenderError::Encode(e.to_string()))
}

fn draw_diagram(d: &Diagram) -> Result<Pixmap, RenderError> {
    // Boxes: each column as wide as its widest text.
    let col_widths: Vec<f32> = d
        .clusters
        .iter()
        .map(|c| {
            c.nodes
                .iter()
                .map(|n| text_width(&n.id, ID_PX).max(text_width(&n.detail, DETAIL_PX)))
                .fold(text_width(&c.title, CLUSTER_TITLE_PX), f32::max)
                + 28.0
        })
        .map(|w| w.max(150.0))
        .collect();
    let edges: Vec<&DiagramEdge> = d.edges.iter().collect();
    let mut index: HashMap<&str, (usize, usize)> = HashMap::new();
    for (ci, c) in d.clusters.iter().enumerate() {
        for (ri, n) in c.nodes.iter().enumerate() {
            index.insert(n.id.as_str(), (ci, ri));
        }
    }
    let edges: Vec<Placed<'_>> = edges
        .into_iter()
        .filter_map(|e| Some((e, *index.get(e.from.as_str())?, *index.get(e.to.as_str())?)))
        .filter(|(_, a, b)| a != b)
        .collect();
    // Routes and the lanes each column needs on each side.
    let mut lanes: HashMap<(usize, Side), usize> = HashMap::new();
    let routes: Vec<Route> = edges
        .iter()
        .map(|(_, a, b)| {
            if a.0 == b.0 {
                if b.1 == a.1 + 1 {
                    Route::Down
                } else {
                    let side = if b.1 > a.1 { Side::Right } else { Side::Left };
                    let n = lanes.entry((a.0, side)).or_insert(0);
                    *n += 1;
                    Route::Lane { side, lane: *n - 1 }
                }
            } else if b.0 > a.0 {
                Route::Across {
                    from_side: Side::Right,
                    to_side: Side::Left,
                }
            } else {
                Route::Across {
                    from_side: Side::Left,
                    to_side: Side::Right,
                }
            }
        })
        .collect();
    let lane_room = |ci: usize, side: Side| {
        lanes
            .get(&(ci, side))
            .map_or(0.0, |n| LANE_STEP * (*n as f32 + 1.0))
    };
    // Column positions.
    let title_h = if d.title.is_empty() { 0.0 } else { 34.0 };
    let top0 = MARGIN + title_h + CLUSTER_TITLE_PX + 2.0 * CLUSTER_PAD;
    let mut boxes: HashMap<(usize, usize), BoxAt> = HashMap::new();
    let mut x = MARGIN;
    let mut cluster_frames = Vec::new();
    for (ci, c) in d.clusters.iter().enumerate() {
        let frame_left = x;
        x += CLUSTER_PAD + lane_room(ci, Side::Left);
        for ri in 0..c.nodes.len() {
            let top = top0 + ri as f32 * (NODE_H + NODE_GAP);
            boxes.insert(
                (ci, ri),
                BoxAt {
                    cluster: ci,
                    row: ri,
                    left: x,
                    top,
                    width: col_widths[ci],
                },
            );
        }
        x += col_widths[ci] + lane_room(ci, Side::Right) + CLUSTER_PAD;
        cluster_frames.push((frame_left, x - frame_left, c.nodes.len()));
        x += COLUMN_GAP;
    }
    let width = (x - COLUMN_GAP + MARGIN).max(320.0);
    let rows = d.clusters.iter().map(|c| c.nodes.len()).max().unwrap_or(0) as f32;
    let stack_h = (rows * NODE_H + (rows - 1.0).max(0.0) * NODE_GAP).max(NODE_H);
    let legend_top = top0 + stack_h + CLUSTER_PAD + 28.0;
    let height = legend_top + if d.legend.is_empty() { 0.0 } else { 30.0 } + MARGIN;
    let (w, h) = (width.ceil() as u32, height.ceil() as u32);
    if w == 0 || h == 0 || w > crate::MAX_SIDE_PX || h > crate::MAX_SIDE_PX {
        return Err(RenderError::BadSize(w, h));
    }
    let mut pixmap = Pixmap::new(w, h).ok_or(RenderError::BadSize(w, h))?;
    pixmap.fill(palette::EXPLORED.color());
    if !d.title.is_empty() {
        draw_text(
            &mut pixmap,
            &d.title,
            (MARGIN, MARGIN),
            TITLE_PX,
            palette::TEXT,
            (HAlign::Left, VAlign::Top),
        );
    }
    // Cluster frames and titles.
    for (c, (left, fw, n)) in d.clusters.iter().zip(&cluster_frames) {
        let top = MARGIN + title_h;
        let nh = *n as f32;
        let fh = CLUSTER_TITLE_PX
            + 3.0 * CLUSTER_PAD
            + (nh * NODE_H + (nh - 1.0).max(0.0) * NODE_GAP).max(0.0);
        rounded_rect(
            &mut pixmap,
            (*left, top),
            (*fw, fh),
            10.0,
            CLUSTER_FILL,
            CLUSTER_EDGE,
        );
        draw_text(
            &mut pixmap,
            &c.title,
            (left + CLUSTER_PAD, top + CLUSTER_PAD * 0.6),
            CLUSTER_TITLE_PX,
            palette::TEXT_MUTED,
            (HAlign::Left, VAlign::Top),
        );
    }
    // Where edge ends sit on box sides: spread when several share a side.
    let mut side_ends: HashMap<(usize, usize, Side), Vec<usize>> = HashMap::new();
    for (k, ((_, a, b), route)) in edges.iter().zip(&routes).enumerate() {
        match *route {
            Route::Down => {}
            Route::Lane { side, .. } => {
                side_ends.entry((a.0, a.1, side)).or_default().push(k);
                side_ends.entry((b.0, b.1, side)).or_default().push(k);
            }
            Route::Across { from_side, to_side } => {
                side_ends.entry((a.0, a.1, from_side)).or_default().push(k);
                side_ends.entry((b.0, b.1, to_side)).or_default().push(k);
            }
        }
    }
    let end_y = |bx: &BoxAt, side: Side, k: usize| -> f32 {
        let list = &side_ends[&(bx.cluster, bx.row, side)];
        let i = list.iter().position(|&j| j == k).unwrap_or(0) as f32;
        let n = list.len() as f32;
        bx.top + NODE_H * (i + 1.0) / (n + 1.0)
    };
    let side_x = |bx: &BoxAt, side: Side| match side {
        Side::Left => bx.left,
        Side::Right => bx.right(),
    };
    // Edges first, boxes over them, labels over everything.
    let mut labels: Vec<(String, Px, EdgeStyle, HAlign)> = Vec::new();
    let mut across: HashMap<(usize, usize), usize> = HashMap::new();
    for (k, ((e, a, b), route)) in edges.iter().zip(&routes).enumerate() {
        let (ba, bb) = (&boxes[a], &boxes[b]);
        let style = e.style;
        match *route {
            Route::Down => {
                let from = (ba.mid_x(), ba.top + NODE_H);
                let to = (bb.mid_x(), bb.top);
                stroke_path(&mut pixmap, &[from, to], None, style);
                arrow_head(&mut pixmap, (to.0, to.1 - 1.0), (0.0, 1.0), style.color);
                labels.push((
                    e.label.clone(),
                    (from.0 + 8.0, 0.5 * (from.1 + to.1)),
                    style,
                    HAlign::Left,
                ));
            }
            Route::Lane { side, lane } => {
                let out = LANE_STEP * (lane as f32 + 1.0);
                let lx = match side {
                    Side::Left => ba.left - out,
                    Side::Right => ba.right() + out,
                };
                let y0 = end_y(ba, side, k);
                let y1 = end_y(bb, side, k);
                let p0 = (side_x(ba, side), y0);
                let p3 = (side_x(bb, side), y1);
                stroke_path(&mut pixmap, &[p0, (lx, y0), (lx, y1), p3], None, style);
                let dir = if side == Side::Right { -1.0 } else { 1.0 };
                arrow_head(&mut pixmap, p3, (dir, 0.0), style.color);
                labels.push((
                    e.label.clone(),
                    (lx, 0.5 * (y0 + y1)),
                    style,
                    HAlign::Center,
                ));
            }
            Route::Across { from_side, to_side } => {
                let p0 = (side_x(ba, from_side), end_y(ba, from_side, k));
                let p3 = (side_x(bb, to_side), end_y(bb, to_side, k));
                let pull = 0.45 * (p3.0 - p0.0);
                let c1 = (p0.0 + pull, p0.1);
                let c2 = (p3.0 - pull, p3.1);
                stroke_path(&mut pixmap, &[p0, p3], Some((c1, c2)), style);
                let dir = if to_side == Side::Left { 1.0 } else { -1.0 };
                arrow_head(&mut pixmap, p3, (dir, 0.0), style.color);
                // Labels of the edges between one pair of columns take turns along the curve.
                let n = across.entry((a.0.min(b.0), a.0.max(b.0))).or_insert(0);
                let t = [0.5, 0.3, 0.7, 0.4, 0.6][*n % 5];
                *n += 1;
                let u = 1.0 - t;
                let at = |q0: f32, q1: f32, q2: f32, q3: f32| {
                    u * u * u * q0 + 3.0 * u * u * t * q1 + 3.0 * u * t * t * q2 + t * t * t * q3
                };
                let mid = (at(p0.0, c1.0, c2.0, p3.0), at(p0.1, c1.1, c2.1, p3.1));
                labels.push((e.label.clone(), mid, style, HAlign::Center));
            }
        }
    }
    for (key, bx) in &boxes {
        let node = &d.clusters[key.0].nodes[key.1];
        rounded_rect(
            &mut pixmap,
            (bx.left, bx.top),
            (bx.width, NODE_H),
            7.0,
            NODE_FILL,
            NODE_EDGE,
        );
        draw_text(
            &mut pixmap,
            &node.id,
            (bx.mid_x(), bx.top + 7.0),
            ID_PX,
            palette::TEXT,
            (HAlign::Center, VAlign::Top),
        );
        draw_text(
            &mut pixmap,
            &node.detail,
            (bx.mid_x(), bx.top + NODE_H - 7.0),
            DETAIL_PX,
            palette::TEXT_MUTED,
            (HAlign::Center, VAlign::Bottom),
        );
    }
    for (text, at, style, halign) in &labels {
        let align = (*halign, VAlign::Middle);
        let [l, t, bw, bh] = text_box(text, *at, LABEL_PX, align);
        fill_rect(
            &mut pixmap,
            (l - 3.0, t - 2.0),
            (bw + 6.0, bh + 4.0),
            palette::EXPLORED.with_alpha(235),
        );
        draw_text(&mut pixmap, text, *at, LABEL_PX, style.color, align);
    }
    // Legend.
    let mut lx = MARGIN;
    for (text, style) in &d.legend {
        let y = legend_top + 10.0;
        stroke_path(&mut pixmap, &[(lx, y), (lx + 36.0, y)], None, *style);
        arrow_head(&mut pixmap, (lx + 40.0, y), (1.0, 0.0), style.color);
        draw_text(
            &mut pixmap,
            text,
            (lx + 48.0, y),
            12.0,
            palette::TEXT,
            (HAlign::Left, VAlign::Middle),
        );
        lx += 48.0 + text_width(text, 12.0) + 28.0;
    }
    Ok(pixmap)
}

const CLUSTER_FILL: Rgba = Rgba::rgb(244, 246, 250);
const CLUSTER_EDGE: Rgba = Rgba::rgb(170, 176, 190);
const NODE_FILL: Rgba = Rgba::rgb(255, 255, 255);
const NODE_EDGE: Rgba = Rgba::rgb(60, 66, 80);

fn paint(color: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(color.color());
    p.anti_alias = true;
    p
}

/// A filled, outlined rectangle with rounded corners.
fn rounded_rect(pixmap: &mut Pixmap, tl: Px, size: Px, r: f32, fill: Rgba, edge: Rgba) {
    let (x, y, w, h) = (tl.0, tl.1, size.0, size.1);
    if !(w > 2.0 * r && h > 2.0 * r) {
        return;
    }
    // Quarter circles by cubic curves (k: the usual 0.5523 circle constant).
    let k = 0.5523 * r;
    let mut pb = PathBuilder::new();
    pb.move_to(x + r, y);
    pb.line_to(x + w - r, y);
    pb.cubic_to(x + w - r + k, y, x + w, y + r - k, x + w, y + r);
    pb.line_to(x + w, y + h - r);
    pb.cubic_to(x + w, y + h - r + k, x + w - r + k, y + h, x + w - r, y + h);
    pb.line_to(x + r, y + h);
    pb.cubic_to(x + r - k, y + h, x, y + h - r + k, x, y + h - r);
    pb.line_to(x, y + r);
    pb.cubic_to(x, y + r - k, x + r - k, y, x + r, y);
    pb.close();
    if let Some(path) = pb.finish() {
        pixmap.fill_path(
            &path,
            &paint(fill),
            tiny_skia::FillRule::Winding,
            Transform::identity(),
            None,
        );
        let stroke = Stroke {
            width: 1.5,
            ..Stroke::default()
        };
        pixmap.stroke_path(&path, &paint(edge), &stroke, Transform::identity(), None);
    }
}

/// Strokes a polyline through `points`, or with `curve` the cubic from the first point to the
/// last with those two control points.
fn stroke_path(pixmap: &mut Pixmap, points: &[Px], curve: Option<(Px, Px)>, style: EdgeStyle) {
    if points.len() < 2 {
        return;
    }
    let mut pb = PathBuilder::new();
    pb.move_to(points[0].0, points[0].1);
    match curve {
        Some((c1, c2)) => {
            let end = points[points.len() - 1];
            pb.cubic_to(
                c1.0,
                c1.1,
                c2.0,
                c2.1,
                end.0 - 4.0 * (end.0 - c2.0).signum(),
                end.1,
            );
        }
        None => {
            for p in &points[1..] {
                pb.line_to(p.0, p.1);
            }
        }
    }
    let stroke = Stroke {
        width: LINE_W,
        line_cap: LineCap::Butt,
        dash: style
            .dashed
            .then(|| StrokeDash::new(vec![7.0, 5.0], 0.0))
            .flatten(),
        ..Stroke::default()
    };
    if let Some(path) = pb.finish() {
        pixmap.stroke_path(
            &path,
            &paint(style.color),
            &stroke,
            Transform::identity(),
            None,
        );
    }
}

/// A filled arrowhead with its tip at `tip`, pointing along the unit vector `dir`.
fn arrow_head(pixmap: &mut Pixmap, tip: Px, dir: (f32, f32), color: Rgba) {
    let back = (tip.0 - dir.0 * HEAD_PX, tip.1 - dir.1 * HEAD_PX);
    let n = (-dir.1 * 0.5 * HEAD_PX, dir.0 * 0.5 * HEAD_PX);
    polygon(
        pixmap,
        &[
            tip,
            (back.0 + n.0, back.1 + n.1),
            (back.0 - n.0, back.1 - n.1),
        ],
        Some(color),
        None,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn style(dashed: bool) -> EdgeStyle {
        EdgeStyle {
            color: palette::VIEW,
            dashed,
        }
    }

    fn diagram() -> Diagram {
        let node = |id: &str| DiagramNode {
            id: id.into(),
            detail: format!("crate {id}"),
        };
        let edge = |from: &str, to: &str, dashed| DiagramEdge {
            from: from.into(),
            to: to.into(),
            label: format!("{from} -> {to}"),
            style: style(dashed),
        };
        Diagram {
            title: "test".into(),
            clusters: vec![
                Cluster {
                    title: "uav0".into(),
                    nodes: vec![node("a"), node("b"), node("c")],
                },
                Cluster {
                    title: "ground".into(),
                    nodes: vec![node("g")],
                },
            ],
            edges: vec![
                edge("a", "b", false),
                edge("b", "c", false),
                edge("c", "a", false),
                edge("a", "c", false),
                edge("b", "g", true),
                edge("g", "b", true),
                edge("x", "a", true),
            ],
            legend: vec![
                ("shared memory".into(), style(false)),
                ("zenoh".into(), style(true)),
            ],
        }
    }

    #[test]
    fn a_diagram_draws_boxes_and_every_kind_of_route() {
        let pixmap = draw_diagram(&diagram()).unwrap();
        assert!(pixmap.width() > 400 && pixmap.height() > 300);
        // The edges' colour is on the picture, and so is the box outline's.
        let count = |c: Rgba| {
            pixmap
                .pixels()
                .iter()
                .filter(|p| {
                    let [r, g, b, _] = c.0;
                    p.red() == r && p.green() == g && p.blue() == b
                })
                .count()
        };
        assert!(count(palette::VIEW) > 500);
        // Box outlines and text: dark pixels (anti-aliased, so not one exact colour).
        let dark = pixmap
            .pixels()
            .iter()
            .filter(|p| p.red() < 110 && p.green() < 110 && p.blue() < 120)
            .count();
        assert!(dark > 300, "{dark}");
        let png = render_diagram(&diagram()).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn an_empty_diagram_is_a_small_picture() {
        let png = render_diagram(&Diagram::default()).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
