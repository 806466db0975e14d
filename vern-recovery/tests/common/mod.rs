//! Helpers shared by the recovery tests.
#![allow(dead_code)]

use vern_core::*;

/// A world of discs in odom: `(x, y, radius, cost)`; everything else costs `ground`.
pub struct World {
    pub ground: f32,
    pub discs: Vec<(f64, f64, f64, f32)>,
}

impl World {
    /// The cost at an odom point.
    pub fn cost(&self, x: f64, y: f64) -> f32 {
        self.discs
            .iter()
            .filter(|d| (x - d.0).hypot(y - d.1) <= d.2)
            .map(|d| d.3)
            .fold(self.ground, f32::max)
    }

    /// The egocentric C_VA of a robot at `pose`: 200 x 200 cells of 5 cm.
    pub fn costmap(&self, pose: Pose2<Odom>) -> Grid<f32> {
        let g = GridGeometry::centered(200, 200, 0.05).unwrap();
        let to_o = pose.costmap_to_frame();
        let mut map = Grid::new(g, 0.0f32);
        for (i, v) in map.data_mut().iter_mut().enumerate() {
            let c = g.cell_center(g.cell(i).unwrap()).unwrap();
            let p = to_o.apply(Point2::new(c.x, c.y));
            *v = self.cost(p.x, p.y);
        }
        map
    }
}

/// An observation of a robot at `pose` commanded `cmd`.
pub fn obs(time: f64, pose: Pose2<Odom>, cmd: Twist2) -> vern_recovery::Observation {
    vern_recovery::Observation {
        time,
        pose,
        command: cmd,
        frozen: false,
        collided: false,
    }
}
