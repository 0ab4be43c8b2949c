//! The recording's messages, built from the cores' values with no I/O.
//!
//! Frames: `world` has x to the right and y up, one unit per cell, so map row `r` (rows count
//! downwards in a map file) spans `y ∈ [H − 1 − r, H − r]` for a floor `H` rows high. Robot
//! `i`'s private frame is `robot_i`, its start cell the unit square at its origin, its rows
//! (downwards in its own map) going to negative y; `/tf` places each `robot_i` in `world` by
//! the robot's true origin, so a believed map is drawn where it belongs without the robot ever
//! knowing where that is.

use foxglove::messages::{
    line_primitive, log, packed_element_field::NumericType, Color, CubePrimitive, FrameTransform,
    FrameTransforms, Grid, LinePrimitive, Log, PackedElementField, Point3, PointCloud, Pose,
    Quaternion, RawImage, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp,
    Vector2, Vector3,
};
use robowire_proto::geom::Pos;

/// The timestamp of tick `tick` ([`super::TICK_NS`] per tick).
pub fn timestamp(tick: u64) -> Timestamp {
    let ns = tick * super::TICK_NS;
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// The centre of map cell `p` in `world`, on a floor `height` rows high.
pub fn world_xy(p: Pos, height: usize) -> (f64, f64) {
    (p.x as f64 + 0.5, height as f64 - 1.0 - p.y as f64 + 0.5)
}

/// The centre of a robot's own cell `p` in its frame `robot_i`.
pub fn own_xy(p: Pos) -> (f64, f64) {
    (p.x as f64 + 0.5, -(p.y as f64) + 0.5)
}

/// No rotation.
const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

fn pose(x: f64, y: f64, z: f64) -> Pose {
    Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(IDENTITY),
    }
}

/// A cube's or sphere's size: `side` along every axis.
fn size(side: f64) -> Option<Vector3> {
    Some(Vector3 {
        x: side,
        y: side,
        z: side,
    })
}

/// An opaque colour from `#rrggbb`.
pub fn colour(hex: &str, a: f64) -> Color {
    let v = u32::from_str_radix(hex.trim_start_matches('#'), 16).unwrap_or(0);
    let c = |shift: u32| ((v >> shift) & 0xff) as f64 / 255.0;
    Color {
        r: c(16),
        g: c(8),
        b: c(0),
        a,
    }
}

/// A grid of `width × height` cells, rows given top (map order) first by `state(x, row)`,
/// each state painted `palette[state]` (RGBA): fields `red`, `green`, `blue`, `alpha` and
/// `state` (the number itself). Its lower-left corner sits at `corner` in `frame`.
pub fn grid(
    frame: &str,
    tick: u64,
    corner: (f64, f64),
    (width, height): (usize, usize),
    state: impl Fn(usize, usize) -> u8,
    palette: &[[u8; 4]],
) -> Grid {
    let mut data = Vec::with_capacity(width * height * 5);
    // Grid rows go up from the corner: the map's bottom row first.
    for row in (0..height).rev() {
        for x in 0..width {
            let s = state(x, row);
            data.extend_from_slice(&palette[s as usize % palette.len()]);
            data.push(s);
        }
    }
    let field = |name: &str, offset: u32| PackedElementField {
        name: name.to_string(),
        offset,
        r#type: NumericType::Uint8 as i32,
    };
    Grid {
        timestamp: Some(timestamp(tick)),
        frame_id: frame.to_string(),
        pose: Some(pose(corner.0, corner.1, 0.0)),
        column_count: width as u32,
        cell_size: Some(Vector2 { x: 1.0, y: 1.0 }),
        row_stride: 5 * width as u32,
        cell_stride: 5,
        fields: vec![
            field("red", 0),
            field("green", 1),
            field("blue", 2),
            field("alpha", 3),
            field("state", 4),
        ],
        data: data.into(),
    }
}

/// The same states as an `rgb8` image, rows top (map order) first: what Rerun draws (its
/// Foxglove decoder turns `RawImage` into an image, not yet `Grid`).
pub fn image(
    frame: &str,
    tick: u64,
    (width, height): (usize, usize),
    state: impl Fn(usize, usize) -> u8,
    palette: &[[u8; 4]],
) -> RawImage {
    let mut data = Vec::with_capacity(width * height * 3);
    for row in 0..height {
        for x in 0..width {
            let c = palette[state(x, row) as usize % palette.len()];
            data.extend_from_slice(&c[..3]);
        }
    }
    RawImage {
        timestamp: Some(timestamp(tick)),
        frame_id: frame.to_string(),
        width: width as u32,
        height: height as u32,
        encoding: "rgb8".into(),
        step: 3 * width as u32,
        data: data.into(),
    }
}

/// The robots as coloured points in `world` (what Rerun draws; Foxglove draws `/robots`):
/// fields `x`, `y`, `z` (float32) and `red`, `green`, `blue`, `alpha`.
pub fn robot_points(tick: u64, robots: &[(u16, Pos)], height: usize) -> PointCloud {
    let mut data = Vec::with_capacity(robots.len() * 16);
    for (i, p) in robots {
        let (x, y) = world_xy(*p, height);
        for v in [x as f32, y as f32, 0.4] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        let c = colour(crate::report::svg::colour(*i as usize), 1.0);
        data.extend([c.r, c.g, c.b, 1.0].map(|v| (v * 255.0).round() as u8));
    }
    let field = |name: &str, offset: u32, t: NumericType| PackedElementField {
        name: name.to_string(),
        offset,
        r#type: t as i32,
    };
    PointCloud {
        timestamp: Some(timestamp(tick)),
        frame_id: "world".into(),
        pose: Some(pose(0.0, 0.0, 0.0)),
        point_stride: 16,
        fields: vec![
            field("x", 0, NumericType::Float32),
            field("y", 4, NumericType::Float32),
            field("z", 8, NumericType::Float32),
            field("red", 12, NumericType::Uint8),
            field("green", 13, NumericType::Uint8),
            field("blue", 14, NumericType::Uint8),
            field("alpha", 15, NumericType::Uint8),
        ],
        data: data.into(),
    }
}

/// The floor's states: 0 obstacle, 1 dirty, 2 clean.
pub const FLOOR_PALETTE: [[u8; 4]; 3] =
    [[68, 68, 68, 255], [230, 159, 0, 255], [245, 245, 245, 255]];

/// A believed map's states: 0 unknown, 1 free and believed dirty, 2 free and believed clean,
/// 3 obstacle.
pub const BELIEF_PALETTE: [[u8; 4]; 4] = [
    [0, 0, 0, 0],
    [230, 159, 0, 150],
    [86, 180, 233, 110],
    [0, 0, 0, 200],
];

/// Where each robot's frame lies in `world`: `origins[i]` is robot `i`'s true start cell.
pub fn transforms(tick: u64, origins: &[Pos], height: usize) -> FrameTransforms {
    FrameTransforms {
        transforms: origins
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let (x, y) = world_xy(*o, height);
                FrameTransform {
                    timestamp: Some(timestamp(tick)),
                    parent_frame_id: "world".into(),
                    child_frame_id: format!("robot_{i}"),
                    translation: Some(Vector3 {
                        x: x - 0.5,
                        y: y - 0.5,
                        z: 0.0,
                    }),
                    rotation: Some(IDENTITY),
                }
            })
            .collect(),
    }
}

/// The robots at their true cells: a cube in the report's colour and its number above it.
pub fn robots(tick: u64, robots: &[(u16, Pos)], height: usize) -> SceneUpdate {
    let mut e = SceneEntity {
        timestamp: Some(timestamp(tick)),
        frame_id: "world".into(),
        id: "robots".into(),
        ..SceneEntity::default()
    };
    for (i, p) in robots {
        let (x, y) = world_xy(*p, height);
        let c = crate::report::svg::colour(*i as usize);
        e.cubes.push(CubePrimitive {
            pose: Some(pose(x, y, 0.4)),
            size: size(0.8),
            color: Some(colour(c, 1.0)),
        });
        e.texts.push(TextPrimitive {
            pose: Some(pose(x, y, 1.3)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Some(colour("#000000", 1.0)),
            text: i.to_string(),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// A robot's goal in its own frame: a sphere, or nothing (the entity emptied) without one.
pub fn goal(tick: u64, robot: u16, goal: Option<Pos>) -> SceneUpdate {
    let mut e = SceneEntity {
        timestamp: Some(timestamp(tick)),
        frame_id: format!("robot_{robot}"),
        id: format!("goal-{robot}"),
        ..SceneEntity::default()
    };
    if let Some(g) = goal {
        let (x, y) = own_xy(g);
        e.spheres.push(SpherePrimitive {
            pose: Some(pose(x, y, 0.3)),
            size: size(0.6),
            color: Some(colour(crate::report::svg::colour(robot as usize), 0.6)),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// One tick's radio: a line per link that delivered a frame (green), lost one (vermillion)
/// or was out of range (grey); `links` are `(from, to, outcome)` with the cells of both ends.
pub fn radio(tick: u64, links: &[(Pos, Pos, Outcome)], height: usize) -> SceneUpdate {
    let kinds = [
        (Outcome::Delivered, "#009E73"),
        (Outcome::Lost, "#D55E00"),
        (Outcome::OutOfRange, "#999999"),
    ];
    let lines = kinds
        .iter()
        .filter_map(|(kind, hex)| {
            let points: Vec<Point3> = links
                .iter()
                .filter(|l| l.2 == *kind)
                .flat_map(|(a, b, _)| [*a, *b])
                .map(|p| {
                    let (x, y) = world_xy(p, height);
                    Point3 { x, y, z: 0.2 }
                })
                .collect();
            (!points.is_empty()).then(|| LinePrimitive {
                r#type: line_primitive::Type::LineList as i32,
                pose: Some(pose(0.0, 0.0, 0.0)),
                thickness: 2.0,
                scale_invariant: true,
                points,
                color: Some(colour(hex, 0.7)),
                ..LinePrimitive::default()
            })
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(tick)),
            frame_id: "world".into(),
            id: "radio".into(),
            lines,
            ..SceneEntity::default()
        }],
    }
}

/// What became of the frames on one link in one tick (a delivery wins over a drop).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// At least one frame arrived.
    Delivered,
    /// Frames were lost by the channel model (or malformed, or queued out).
    Lost,
    /// The receiver was out of range.
    OutOfRange,
}

/// A log line: `error` for something that must not happen (a wrong offset).
pub fn log_line(tick: u64, name: &str, message: String, error: bool) -> Log {
    Log {
        timestamp: Some(timestamp(tick)),
        level: if error {
            log::Level::Error
        } else {
            log::Level::Info
        } as i32,
        message,
        name: name.to_string(),
        file: String::new(),
        line: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_rows_go_down_and_world_y_goes_up() {
        // A floor 3 rows high: row 0 (top) is y ∈ [2, 3], row 2 (bottom) y ∈ [0, 1].
        assert_eq!(world_xy(Pos::new(0, 0), 3), (0.5, 2.5));
        assert_eq!(world_xy(Pos::new(4, 2), 3), (4.5, 0.5));
        // A robot whose origin is cell (4, 2) sees its own cell (0, 0) there, (1, 1) one right
        // and one down.
        let tf = transforms(0, &[Pos::new(4, 2)], 3);
        let t = tf.transforms[0].translation.unwrap();
        let (ox, oy) = own_xy(Pos::new(1, 1));
        assert_eq!((t.x + ox, t.y + oy), world_xy(Pos::new(5, 3), 3));
        assert_eq!(timestamp(15), Timestamp::new(1, 500_000_000));
    }

    #[test]
    fn a_grid_stores_the_bottom_row_first_with_each_states_colour() {
        // Two rows: the top one (row 0) holds states 0 1, the bottom one 2 0.
        let g = grid(
            "world",
            3,
            (0.0, 0.0),
            (2, 2),
            |x, row| [[0u8, 1], [2, 0]][row][x],
            &FLOOR_PALETTE,
        );
        assert_eq!((g.column_count, g.row_stride, g.cell_stride), (2, 10, 5));
        let states: Vec<u8> = g.data.chunks(5).map(|c| c[4]).collect();
        assert_eq!(states, [2, 0, 0, 1]);
        assert_eq!(&g.data[0..4], &FLOOR_PALETTE[2]);
        assert_eq!(g.fields.len(), 5);
    }
}
