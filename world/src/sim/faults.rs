//! A robot's death and its return: taken off the floor, put back in the frame it started in.

use super::World;
use robowire_proto::ids::AgentId;

impl World {
    /// Marks `agent` dead: its robot is taken off the floor (it blocks no one, and the cell it
    /// stood on can still be cleaned by the others) and takes no further part.
    pub fn mark_dead(&mut self, agent: AgentId) {
        let r = &mut self.robots[agent.index()];
        if r.alive {
            r.alive = false;
            self.dead_agents += 1;
            self.occupancy.rebuild(&self.grid, &self.robots);
        }
    }

    /// Takes a restarted `agent` back in: its robot is put back on the cell it left, or, when a
    /// live robot stands there now, on the nearest free cell without one. Its frame stays the
    /// one it started in (peers' offsets to it stay right): until one of its steps arrives,
    /// its observations give its pose in that frame.
    pub fn rejoin(&mut self, agent: AgentId) {
        let from = self.robots[agent.index()].pos;
        let mut place = from;
        if self.robot_at(from).is_some() {
            let g = &self.grid;
            let start = g.index(from).expect("on the grid");
            let free = |i: usize| g.is_free(g.pos(i));
            let empty = |i: usize| self.robot_at(g.pos(i)).is_none();
            if let Some(i) =
                robowire_proto::flood::nearest(g.width(), g.height(), start, free, empty)
            {
                place = g.pos(i);
            }
        }
        let r = &mut self.robots[agent.index()];
        r.pos = place;
        r.alive = true;
        r.last = None;
        r.relocalise = true;
        self.rejoined_agents += 1;
        self.occupancy.rebuild(&self.grid, &self.robots);
    }
}
