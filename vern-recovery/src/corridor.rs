//! Whether the straight segment from the robot to a point crosses only free or pliable cells:
//! the constraint of the paper's recovery point (VERN, Eq. 11, `(p - p_rob) in Free ∪ Grass`),
//! widened by a clearance so that the body fits, not only its centre line.

use vern_core::{Costmap, Grid, GridGeometry, Point2};

/// The cells a robot of the given clearance cannot stand on, rebuilt from a cost map.
#[derive(Clone, Debug, Default)]
pub(crate) struct Corridor {
    blocked: Option<Grid<bool>>,
}

impl Corridor {
    /// Marks every cell at or above `traversable_below` (and NaN), grown by `clearance` metres.
    pub(crate) fn build(&mut self, costmap: &Grid<f32>, traversable_below: f32, clearance: f64) {
        let g = *costmap.geometry();
        let blocked = match &mut self.blocked {
            Some(b) if *b.geometry() == g => {
                b.fill(false);
                b
            }
            slot => slot.insert(Grid::new(g, false)),
        };
        let clearance = clearance.max(0.0);
        for (i, &v) in costmap.data().iter().enumerate() {
            let ok = v < traversable_below;
            if ok {
                continue;
            }
            match g.cell(i).and_then(|c| g.cell_center(c)) {
                Some(centre) if clearance > 0.0 => {
                    blocked.for_each_in_disc(centre, clearance, |_, b| *b = true);
                }
                _ => blocked.data_mut()[i] = true,
            }
        }
    }

    /// [`Corridor::build`] with `clearance`, or, for a robot whose body already keeps less
    /// (`start`, m: it slid there, or a trunk turned up beside it, and every corridor would be
    /// blocked at its own feet), with what it keeps less a cell: the segment is tested cell by
    /// cell, and the robot's cell centre may lie nearer than the robot.
    pub(crate) fn build_leaving(
        &mut self,
        costmap: &Grid<f32>,
        traversable_below: f32,
        clearance: f64,
        start: f64,
    ) {
        let clearance = if start < clearance {
            (start - costmap.resolution()).max(0.0)
        } else {
            clearance
        };
        self.build(costmap, traversable_below, clearance);
    }

    /// The distance from the robot (the origin) to the centre of the nearest cell at or above
    /// `traversable_below` (or NaN) within `up_to` metres, else `up_to`.
    pub(crate) fn start_clearance(costmap: &Grid<f32>, traversable_below: f32, up_to: f64) -> f64 {
        Self::clearance_at(costmap, traversable_below, Point2::new(0.0, 0.0), up_to)
    }

    /// The distance from `at` to the centre of the nearest cell at or above
    /// `traversable_below` (or NaN) within `up_to` metres, else `up_to`.
    pub(crate) fn clearance_at(
        costmap: &Grid<f32>,
        traversable_below: f32,
        at: Point2<Costmap>,
        up_to: f64,
    ) -> f64 {
        let g = costmap.geometry();
        let mut nearest = up_to.max(0.0);
        for (i, &v) in costmap.data().iter().enumerate() {
            if v < traversable_below {
                continue;
            }
            if let Some(c) = g.cell(i).and_then(|c| g.cell_center(c)) {
                nearest = nearest.min((c.x - at.x).hypot(c.y - at.y));
            }
        }
        nearest
    }

    /// `true` when every point of the segment from the robot (the origin) to `to` lies on the
    /// map on a cell that is not blocked. Sampled every half cell.
    pub(crate) fn clear_to(&self, to: Point2<Costmap>) -> bool {
        self.clear_between(Point2::new(0.0, 0.0), to)
    }

    /// `true` when every point of the segment from `from` to `to` lies on the map on a cell
    /// that is not blocked. Sampled every half cell.
    pub(crate) fn clear_between(&self, from: Point2<Costmap>, to: Point2<Costmap>) -> bool {
        let Some(b) = &self.blocked else {
            return false;
        };
        let g: &GridGeometry = b.geometry();
        let (dx, dy) = (to.x - from.x, to.y - from.y);
        let len = dx.hypot(dy);
        if !len.is_finite() {
            return false;
        }
        let n = (len / (0.5 * g.resolution())).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            g.index_of(nalgebra::Point2::new(from.x + dx * t, from.y + dy * t))
                .is_some_and(|i| !b.data()[i])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::Cell;

    fn lethal() -> f32 {
        vern_costmap::ClearWeights::default().lethal_threshold()
    }

    #[test]
    fn a_blocked_cell_blocks_the_segments_through_its_clearance() {
        let mut map = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 10.0f32);
        let c = map
            .geometry()
            .cell_of(nalgebra::Point2::new(1.0, 0.0))
            .unwrap();
        *map.get_mut(c).unwrap() = 100.0;
        let mut corridor = Corridor::default();
        corridor.build(&map, lethal(), 0.2);
        assert!(!corridor.clear_to(Point2::new(2.0, 0.0)));
        assert!(!corridor.clear_to(Point2::new(2.0, 0.3))); // passes 0.15 m from it
        assert!(corridor.clear_to(Point2::new(2.0, 0.9)));
        assert!(corridor.clear_to(Point2::new(-2.0, 0.0)));
        assert!(!corridor.clear_to(Point2::new(9.0, 0.0))); // off the map
        *map.get_mut(Cell::new(0, 0)).unwrap() = f32::NAN;
        corridor.build(&map, lethal(), 0.0);
        assert!(!corridor.clear_to(Point2::new(2.0, 0.0)));
    }

    #[test]
    fn start_clearance_is_the_distance_to_the_nearest_blocked_cell() {
        let mut map = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 10.0f32);
        assert_eq!(Corridor::start_clearance(&map, lethal(), 0.3), 0.3);
        let c = map
            .geometry()
            .cell_of(nalgebra::Point2::new(0.0, 0.26))
            .unwrap();
        *map.get_mut(c).unwrap() = f32::INFINITY;
        let d = Corridor::start_clearance(&map, lethal(), 0.3);
        // The cell's centre, 0.275 m to the left of the origin (cells of 5 cm on a grid
        // centred on a corner).
        assert!((d - 0.025f64.hypot(0.275)).abs() < 1e-9, "{d}");
        assert_eq!(Corridor::start_clearance(&map, lethal(), 0.1), 0.1);
    }
}
