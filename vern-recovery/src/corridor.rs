//! Whether the straight segment from the robot to a point crosses only free or pliable cells:
//! the constraint of the paper's recovery point (VERN, Eq. 11, `(p - p_rob) in Free ∪ Grass`),
//! widened by a clearance so that the body fits, not only its centre line.

use vern_core::{Costmap, DistanceField, Point2, RecoveryRequest};

/// The cells a robot of a given clearance cannot stand on: those whose centre lies within the
/// clearance of a cell that is not traversable (at or above `traversable_below`, or NaN), read
/// from the request's distance field, or from one of its own when the request lends none.
///
/// Each test reads the field of the request it is given, so [`Corridor::prepare`] and the tests
/// after it take the same request.
#[derive(Clone, Debug, Default)]
pub(crate) struct Corridor {
    /// Built only for a request that lends no field (boxed: most behaviours never need it).
    own: Option<Box<DistanceField>>,
    /// The clearance as [`DistanceField::reach_cells2`]: blocked cells are at most this far.
    reach: f64,
}

impl Corridor {
    /// The distance field of `req`: its own when it fits the request's map and threshold, else
    /// the one [`Corridor::prepare`] built.
    fn field<'a>(&'a self, req: &RecoveryRequest<'a>) -> Option<&'a DistanceField> {
        match req.distance {
            Some(f) if f.fits(req.costmap.geometry(), req.traversable_below) => Some(f),
            _ => self.own.as_deref(),
        }
    }

    /// Makes the field of `req` ready: builds one only when the request lends none that fits.
    pub(crate) fn prepare(&mut self, req: &RecoveryRequest<'_>) {
        let fits = req
            .distance
            .is_some_and(|f| f.fits(req.costmap.geometry(), req.traversable_below));
        if !fits {
            self.own
                .get_or_insert_default()
                .build(req.costmap, req.traversable_below);
        }
    }

    /// [`Corridor::prepare`], and the corridor for a clearance of `clearance` m.
    pub(crate) fn build(&mut self, req: &RecoveryRequest<'_>, clearance: f64) {
        self.prepare(req);
        self.open(req, clearance, None);
    }

    /// The corridor for a clearance of `clearance` m after [`Corridor::prepare`] of `req`; for a
    /// robot whose body already keeps less (`start`, m: it slid there, or a trunk turned up
    /// beside it, and every corridor would be blocked at its own feet), with what it keeps less
    /// a cell: the segment is tested cell by cell, and the robot's cell centre may lie nearer
    /// than the robot.
    pub(crate) fn open(&mut self, req: &RecoveryRequest<'_>, clearance: f64, start: Option<f64>) {
        let clearance = clearance.max(0.0);
        let clearance = match start {
            Some(start) if start < clearance => (start - req.costmap.resolution()).max(0.0),
            _ => clearance,
        };
        self.reach = self.field(req).map_or(0.0, |f| f.reach_cells2(clearance));
    }

    /// After [`Corridor::prepare`] of `req`: the distance from `at` to the centre of the nearest
    /// cell that is not traversable within `up_to` metres, else `up_to`.
    pub(crate) fn clearance_at(
        &self,
        req: &RecoveryRequest<'_>,
        at: Point2<Costmap>,
        up_to: f64,
    ) -> f64 {
        self.field(req)
            .and_then(|f| f.nearest_within(nalgebra::Point2::new(at.x, at.y), up_to))
            .unwrap_or(up_to.max(0.0))
    }

    /// `true` when every point of the segment from the robot (the origin) to `to` lies on the
    /// map on a cell that is not blocked. Sampled every half cell.
    pub(crate) fn clear_to(&self, req: &RecoveryRequest<'_>, to: Point2<Costmap>) -> bool {
        self.clear_between(req, Point2::new(0.0, 0.0), to)
    }

    /// `true` when every point of the segment from `from` to `to` lies on the map on a cell
    /// that is not blocked. Sampled every half cell.
    pub(crate) fn clear_between(
        &self,
        req: &RecoveryRequest<'_>,
        from: Point2<Costmap>,
        to: Point2<Costmap>,
    ) -> bool {
        let Some((field, g)) = self.field(req).and_then(|f| Some((f, f.geometry()?))) else {
            return false;
        };
        let (dx, dy) = (to.x - from.x, to.y - from.y);
        let len = dx.hypot(dy);
        if !len.is_finite() {
            return false;
        }
        let n = (len / (0.5 * g.resolution())).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            g.index_of(nalgebra::Point2::new(from.x + dx * t, from.y + dy * t))
                .is_some_and(|i| field.cells2(i) as f64 > self.reach)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::{Body, Cell, Grid, GridGeometry, Phenomenon, Pose2};

    fn lethal() -> f32 {
        vern_costmap::ClearWeights::default().lethal_threshold()
    }

    fn req<'a>(map: &'a Grid<f32>, distance: Option<&'a DistanceField>) -> RecoveryRequest<'a> {
        RecoveryRequest {
            time: 0.0,
            pose: Pose2::default(),
            goal: Point2::new(5.0, 0.0),
            costmap: map,
            body: Body::spot(),
            without_own_spots: None,
            traversable_below: lethal(),
            phenomenon: Phenomenon::Entrapment,
            speed_limit: None,
            distance,
        }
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
        let r = req(&map, None);
        corridor.build(&r, 0.2);
        assert!(!corridor.clear_to(&r, Point2::new(2.0, 0.0)));
        assert!(!corridor.clear_to(&r, Point2::new(2.0, 0.3))); // passes 0.15 m from it
        assert!(corridor.clear_to(&r, Point2::new(2.0, 0.9)));
        assert!(corridor.clear_to(&r, Point2::new(-2.0, 0.0)));
        assert!(!corridor.clear_to(&r, Point2::new(9.0, 0.0))); // off the map
        *map.get_mut(Cell::new(0, 0)).unwrap() = f32::NAN;
        let r = req(&map, None);
        corridor.build(&r, 0.0);
        assert!(!corridor.clear_to(&r, Point2::new(2.0, 0.0)));
    }

    #[test]
    fn a_lent_field_is_read_and_one_that_does_not_fit_is_not() {
        let mut map = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 10.0f32);
        let c = map
            .geometry()
            .cell_of(nalgebra::Point2::new(1.0, 0.0))
            .unwrap();
        *map.get_mut(c).unwrap() = 100.0;
        let lent = DistanceField::new(&map, lethal());
        let mut corridor = Corridor::default();
        let r = req(&map, Some(&lent));
        corridor.build(&r, 0.2);
        assert!(corridor.own.is_none(), "built a field of its own");
        assert!(!corridor.clear_to(&r, Point2::new(2.0, 0.0)));
        assert!(corridor.clear_to(&r, Point2::new(2.0, 0.9)));
        // A field of the map at another threshold sees no lethal cell: it is not read.
        let other = DistanceField::new(&map, f32::INFINITY);
        let r = req(&map, Some(&other));
        corridor.build(&r, 0.2);
        assert!(!corridor.clear_to(&r, Point2::new(2.0, 0.0)));
    }

    #[test]
    fn the_clearance_is_the_distance_to_the_nearest_blocked_cell() {
        let mut map = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 10.0f32);
        let mut corridor = Corridor::default();
        let origin = Point2::new(0.0, 0.0);
        let r = req(&map, None);
        corridor.prepare(&r);
        assert_eq!(corridor.clearance_at(&r, origin, 0.3), 0.3);
        let c = map
            .geometry()
            .cell_of(nalgebra::Point2::new(0.0, 0.26))
            .unwrap();
        *map.get_mut(c).unwrap() = f32::INFINITY;
        let r = req(&map, None);
        corridor.prepare(&r);
        let d = corridor.clearance_at(&r, origin, 0.3);
        // The cell's centre, 0.275 m to the left of the origin (cells of 5 cm on a grid
        // centred on a corner).
        assert!((d - 0.025f64.hypot(0.275)).abs() < 1e-9, "{d}");
        assert_eq!(corridor.clearance_at(&r, origin, 0.1), 0.1);
        // A start nearer than the clearance opens a corridor a cell narrower than it keeps.
        corridor.open(&r, 0.3, Some(d));
        assert!(corridor.clear_to(&r, Point2::new(0.0, -2.0)));
    }
}
