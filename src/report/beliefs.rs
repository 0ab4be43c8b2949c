//! What each robot believed at the end, read back from `run.mcap`: its last recorded
//! `/robot_<i>/belief` grid, placed on the floor by the last `/tf` (the robot's true origin),
//! so the report can draw it over the truth and count the cells where the two disagree.

use crate::record::roles::topic;
use anyhow::{Context, Result};
use foxglove::messages::{FrameTransforms, Grid};
use foxglove::Decode;
use std::collections::BTreeMap;
use std::path::Path;

/// One robot's believed map in map cells (x right, y down): `state` as the recording has it
/// (1 free and believed dirty, 2 free and believed clean, 3 obstacle; unknown cells absent).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Believed {
    /// The robot.
    pub robot: u16,
    /// The tick of the grid.
    pub tick: u64,
    /// Known cells and their states.
    pub cells: Vec<((i32, i32), u8)>,
}

/// The last believed map of every robot in `dir/run.mcap` (`None` without a recording), on a
/// floor `height` rows high.
pub fn read(dir: &Path, height: usize) -> Result<Option<Vec<Believed>>> {
    let path = dir.join("run.mcap");
    let Ok(bytes) = std::fs::read(&path) else {
        return Ok(None);
    };
    let mut last: BTreeMap<u16, (u64, Vec<u8>)> = BTreeMap::new();
    let mut tf: Option<Vec<u8>> = None;
    let stream = mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{}: not an MCAP file", path.display()))?;
    for m in stream {
        let m = m.with_context(|| format!("{}: a broken record", path.display()))?;
        let t = &m.channel.topic;
        if t == topic::TF {
            tf = Some(m.data.into_owned());
        } else if let Some(i) = robot_of(t) {
            if last.get(&i).is_none_or(|(at, _)| m.log_time >= *at) {
                last.insert(i, (m.log_time, m.data.into_owned()));
            }
        }
    }
    let Some(tf) = tf else {
        return Ok(Some(Vec::new()));
    };
    let tf = FrameTransforms::decode(&tf[..])
        .map_err(|e| anyhow::anyhow!("{}: /tf: {e}", path.display()))?;
    let mut out = Vec::new();
    for (robot, (at, data)) in last {
        let g = Grid::decode(&data[..])
            .map_err(|e| anyhow::anyhow!("{}: robot {robot}'s belief: {e}", path.display()))?;
        let frame = format!("robot_{robot}");
        let Some(t) = tf.transforms.iter().find(|t| t.child_frame_id == frame) else {
            continue;
        };
        let shift = t.translation.map_or((0.0, 0.0), |v| (v.x, v.y));
        out.push(Believed {
            robot,
            tick: at / crate::record::TICK_NS,
            cells: cells_of(&g, shift, height),
        });
    }
    Ok(Some(out))
}

fn robot_of(topic: &str) -> Option<u16> {
    topic
        .strip_prefix("/robot_")?
        .strip_suffix("/belief")?
        .parse()
        .ok()
}

/// The known cells of a belief grid in map cells: grid cell (column c, row r up from its
/// corner) lies at `corner + (c, r)` in the robot's frame, plus `shift` in `world`, whose
/// unit square at (x, y) is map cell (x, height − 1 − y).
pub fn cells_of(g: &Grid, shift: (f64, f64), height: usize) -> Vec<((i32, i32), u8)> {
    let corner = g
        .pose
        .and_then(|p| p.position)
        .map_or((0.0, 0.0), |v| (v.x, v.y));
    let (w, stride) = (g.column_count as usize, g.cell_stride.max(1) as usize);
    let row_stride = g.row_stride.max(1) as usize;
    let rows = g.data.len() / row_stride;
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..w {
            let state = g.data[r * row_stride + c * stride + 4];
            if state == 0 {
                continue;
            }
            let x = (corner.0 + c as f64 + shift.0).round() as i32;
            let y = (corner.1 + r as f64 + shift.1).round() as i32;
            out.push(((x, height as i32 - 1 - y), state));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::scene;
    use robowire_proto::geom::Pos;

    #[test]
    fn a_belief_grid_lands_on_the_map_cells_it_describes() {
        // A robot whose origin is map cell (4, 2) on a floor 6 rows high knows its own cells
        // (0, 0) free and (1, 1) an obstacle: map cells (4, 2) and (5, 3).
        let g = scene::grid(
            "robot_0",
            1,
            (0.0, -1.0),
            (2, 2),
            |x, row| [[1u8, 0], [0, 3]][row][x],
            &scene::BELIEF_PALETTE,
        );
        let tf = scene::transforms(1, &[Pos::new(4, 2)], 6);
        let t = tf.transforms[0].translation.unwrap();
        let mut cells = cells_of(&g, (t.x, t.y), 6);
        cells.sort();
        assert_eq!(cells, [((4, 2), 1), ((5, 3), 3)]);
    }
}
