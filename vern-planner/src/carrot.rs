//! The guide path's carrot between replans: a [`GuidePath`] planned at most once every
//! [`GuideConfig::replan_period`] seconds, its carrot and the path up to it kept in odom so
//! that they stay on the ground while the egocentric map moves with the robot.

use vern_core::{Costmap, DistanceField, Grid, Odom, Point2, Pose2};

use crate::error::Result;
use crate::guide::{GuideConfig, GuidePath};

/// Where the planner heads each cycle when it follows a guide path.
///
/// # Examples
/// A wall 2 m ahead with a gap on the left: the carrot lies towards the gap, and between
/// replans it stays where it was on the ground as the robot moves.
/// ```
/// use vern_core::*;
/// use vern_planner::{Carrot, GuideConfig};
/// let mut c = Grid::new(GridGeometry::centered(160, 160, 0.05)?, 0.0f32);
/// for row in 0..160 {
///     let y = -4.0 + (row as f64 + 0.5) * 0.05;
///     if !(1.0..2.0).contains(&y) {
///         if let Some(v) = c.get_mut(Cell::new(120, row)) {
///             *v = 100.0; // x = 2.0
///         }
///     }
/// }
/// let mut carrot = Carrot::new(GuideConfig::default())?;
/// let goal = Point2::<Odom>::new(3.5, 0.0);
/// let target = carrot.target(&c, 46.0, None, Pose2::default(), goal, 0.0);
/// assert!(target.y > 0.5, "{target:?}");
/// // 0.1 s later, 10 cm on: not due for a replan, the same point in odom.
/// let moved = carrot.target(&c, 46.0, None, Pose2::new(0.1, 0.0, 0.0), goal, 0.1);
/// assert_eq!(moved, target);
/// assert!(!carrot.path().is_empty());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct Carrot {
    guide: GuidePath,
    /// The carrot in odom and when it was planned, s.
    carrot: Option<(Point2<Odom>, f64)>,
    /// The path from the robot as far as the carrot, in odom, as last planned.
    path_odom: Vec<Point2<Odom>>,
    /// `path_odom` in the egocentric frame of the last [`Carrot::target`] call.
    path_ego: Vec<Point2<Costmap>>,
}

impl Carrot {
    /// A carrot over guide paths planned with `config`.
    ///
    /// # Errors
    /// As [`GuideConfig::validate`].
    pub fn new(config: GuideConfig) -> Result<Self> {
        Ok(Self {
            guide: GuidePath::new(config)?,
            carrot: None,
            path_odom: Vec::new(),
            path_ego: Vec::new(),
        })
    }

    /// The guide path planner.
    pub fn guide(&self) -> &GuidePath {
        &self.guide
    }

    /// The point to head for this cycle, odom: the carrot of a guide path over `costmap`
    /// (egocentric at `pose`; cells at or above `lethal_threshold` are lethal) towards `goal`,
    /// replanned when [`GuideConfig::replan_period`] has passed since the last plan, else the
    /// last carrot; `goal` itself when no path was found. Each replan keeps to the previous
    /// path (the guide's hysteresis). `distance` is the distance field of `costmap` where the
    /// caller built one ([`GuidePath::plan_from`]).
    pub fn target(
        &mut self,
        costmap: &Grid<f32>,
        lethal_threshold: f32,
        distance: Option<&DistanceField>,
        pose: Pose2<Odom>,
        goal: Point2<Odom>,
        time: f64,
    ) -> Point2<Odom> {
        let to_c = pose.frame_to_costmap();
        let period = self.guide.config().replan_period;
        let due = self.carrot.is_none_or(|(_, t)| time - t >= period);
        if due {
            let to_odom = pose.costmap_to_frame();
            // The previous path, in this cycle's frame, for the guide's hysteresis.
            self.path_ego.clear();
            self.path_ego
                .extend(self.path_odom.iter().map(|&p| to_c.apply(p)));
            self.carrot = self
                .guide
                .plan_from(
                    costmap,
                    lethal_threshold,
                    to_c.apply(goal),
                    &self.path_ego,
                    distance,
                )
                .map(|c| (to_odom.apply(c), time));
            // The path as far as the carrot, kept in odom until the next plan.
            self.path_odom.clear();
            if let Some((carrot, _)) = self.carrot {
                let carrot_c = to_c.apply(carrot);
                for &p in self.guide.path() {
                    self.path_odom.push(to_odom.apply(p));
                    if p.distance(carrot_c) < 1e-9 {
                        break;
                    }
                }
            }
        }
        self.path_ego.clear();
        self.path_ego
            .extend(self.path_odom.iter().map(|&p| to_c.apply(p)));
        self.carrot.map_or(goal, |(c, _)| c)
    }

    /// The path from the robot as far as the carrot, in the egocentric frame of the last
    /// [`Carrot::target`] call, nearest point first: a planner's
    /// [`PlanRequest::path`](vern_core::PlanRequest::path).
    pub fn path(&self) -> &[Point2<Costmap>] {
        &self.path_ego
    }

    /// Forgets the carrot and the path: the next call replans.
    pub fn reset(&mut self) {
        self.carrot = None;
        self.path_odom.clear();
        self.path_ego.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::GridGeometry;

    #[test]
    fn a_replan_comes_when_its_period_has_passed_and_after_a_reset() {
        let free = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 0.0f32);
        let mut carrot = Carrot::new(GuideConfig::default()).unwrap();
        let goal = Point2::<Odom>::new(10.0, 0.0);
        let first = carrot.target(&free, 50.0, None, Pose2::default(), goal, 0.0);
        assert!(first.x > 2.0 && first.y.abs() < 0.1, "{first:?}");
        // Half a metre on, within the period: the same carrot; past it: a new one ahead.
        let pose = Pose2::new(0.5, 0.0, 0.0);
        assert_eq!(carrot.target(&free, 50.0, None, pose, goal, 0.2), first);
        let later = carrot.target(&free, 50.0, None, pose, goal, 0.3);
        assert!(later.x > first.x + 0.4, "{later:?} after {first:?}");
        // The path handed to the planner starts at the robot, in this cycle's frame.
        assert!(carrot.path()[0].x.abs() < 0.1, "{:?}", carrot.path()[0]);
        carrot.reset();
        assert!(carrot.path().is_empty());
        let pose = Pose2::new(1.0, 0.0, 0.0);
        let fresh = carrot.target(&free, 50.0, None, pose, goal, 0.31);
        assert!(fresh.x > later.x + 0.4, "{fresh:?} after {later:?}");
    }

    #[test]
    fn no_path_heads_for_the_goal() {
        // A goal that is not finite: no plan, the goal itself.
        let free = Grid::new(GridGeometry::centered(40, 40, 0.05).unwrap(), 0.0f32);
        let mut carrot = Carrot::new(GuideConfig::default()).unwrap();
        let goal = Point2::<Odom>::new(f64::NAN, 0.0);
        assert!(
            carrot
                .target(&free, 50.0, None, Pose2::default(), goal, 0.0)
                .x
                .is_nan()
        );
        assert!(carrot.path().is_empty());
    }
}
