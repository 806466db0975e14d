//! A path given from outside (a global planner's, such as the one Nav2's `FollowPath` action
//! carries): the point the navigator heads for is taken along it, a lookahead ahead of where
//! the robot is, and progress along it never goes back.

use vern_core::{Odom, Point2};

use super::NavigatorError;

/// The most points a followed path may hold (a 5 km path at Nav2's 5 cm spacing).
pub const MAX_PATH_POINTS: usize = 100_000;

/// How far along the path the robot's nearest point is looked for, beyond the last one, as a
/// multiple of the lookahead: a path that loops back past the robot is not cut short.
const SEARCH_LOOKAHEADS: f64 = 2.0;

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct FollowedPath {
    points: Vec<Point2<Odom>>,
    /// The segment the robot was last nearest, and the nearest point on it.
    at: usize,
    at_point: Point2<Odom>,
}

impl FollowedPath {
    pub(crate) fn new(points: &[Point2<Odom>]) -> Result<Self, NavigatorError> {
        if points.is_empty() {
            return Err(NavigatorError::BadInput("a path to follow has no point"));
        }
        if points.len() > MAX_PATH_POINTS {
            return Err(NavigatorError::BadInput(
                "a path to follow has more than MAX_PATH_POINTS points",
            ));
        }
        if !points.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
            return Err(NavigatorError::BadInput(
                "a path to follow holds a point that is not finite",
            ));
        }
        Ok(Self {
            points: points.to_vec(),
            at: 0,
            at_point: points[0],
        })
    }

    pub(crate) fn points(&self) -> &[Point2<Odom>] {
        &self.points
    }

    /// The path's end: the goal.
    pub(crate) fn end(&self) -> Point2<Odom> {
        self.points[self.points.len() - 1]
    }

    /// The nearest point to `from` on the segments from the last one on, within
    /// `SEARCH_LOOKAHEADS` lookaheads of path: its segment and the point.
    fn nearest(&self, from: Point2<Odom>, lookahead: f64) -> (usize, Point2<Odom>) {
        let mut best = (self.at, self.at_point, f64::INFINITY);
        // Path length from the last nearest point to the start of each segment.
        let mut walked = -self.points[self.at].distance(self.at_point);
        let last = self.points.len() - 1;
        for i in self.at..last.max(self.at + 1) {
            // Segments that start within the window.
            if walked > SEARCH_LOOKAHEADS * lookahead {
                break;
            }
            let (a, b) = (self.points[i], self.points[(i + 1).min(last)]);
            let p = project(from, a, b);
            let d = p.distance(from);
            if d < best.2 {
                best = (i, p, d);
            }
            walked += a.distance(b);
        }
        (best.0, best.1)
    }

    /// The point `lookahead` metres along the path past the robot's nearest point to `from`
    /// (the path's end when less is left), and the robot's progress recorded.
    pub(crate) fn carrot(&mut self, from: Point2<Odom>, lookahead: f64) -> Point2<Odom> {
        let (mut i, mut at) = self.nearest(from, lookahead);
        (self.at, self.at_point) = (i, at);
        let last = self.points.len() - 1;
        let mut left = lookahead.max(0.0);
        while i < last {
            let next = self.points[i + 1];
            let d = at.distance(next);
            if d >= left {
                let f = if d > 0.0 { left / d } else { 0.0 };
                return Point2::new(at.x + (next.x - at.x) * f, at.y + (next.y - at.y) * f);
            }
            left -= d;
            at = next;
            i += 1;
        }
        self.end()
    }

    /// The length of path left from the robot's nearest point to `from` to the end, m.
    pub(crate) fn remaining(&self, from: Point2<Odom>, lookahead: f64) -> f64 {
        let (i, at) = self.nearest(from, lookahead);
        let mut left = 0.0;
        let mut p = at;
        for q in &self.points[i + 1..] {
            left += p.distance(*q);
            p = *q;
        }
        left
    }
}

/// The point of segment `a`-`b` nearest `p`.
fn project(p: Point2<Odom>, a: Point2<Odom>, b: Point2<Odom>) -> Point2<Odom> {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len2 = dx * dx + dy * dy;
    if len2 <= 0.0 {
        return a;
    }
    let t = (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0);
    Point2::new(a.x + dx * t, a.y + dy * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: &[(f64, f64)]) -> FollowedPath {
        let p: Vec<Point2<Odom>> = points.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        FollowedPath::new(&p).unwrap()
    }

    fn near(p: Point2<Odom>, x: f64, y: f64) -> bool {
        (p.x - x).abs() < 1e-9 && (p.y - y).abs() < 1e-9
    }

    #[test]
    fn the_carrot_is_a_lookahead_along_the_path_round_its_corners() {
        // An L: 4 m along x, then 4 m along y.
        let mut p = path(&[(0.0, 0.0), (4.0, 0.0), (4.0, 4.0)]);
        assert!(near(p.carrot(Point2::new(0.0, 0.5), 3.0), 3.0, 0.0));
        // From (3, 0): 1 m to the corner, then 2 m up.
        assert!(near(p.carrot(Point2::new(3.0, 0.0), 3.0), 4.0, 2.0));
        assert!((p.remaining(Point2::new(3.0, 0.0), 3.0) - 5.0).abs() < 1e-9);
        // Near the end: the end.
        assert!(near(p.carrot(Point2::new(4.0, 3.5), 3.0), 4.0, 4.0));
        let mut one = path(&[(2.0, 1.0)]);
        assert!(near(one.carrot(Point2::new(0.0, 0.0), 3.0), 2.0, 1.0));
    }

    #[test]
    fn progress_never_goes_back_to_a_part_of_the_path_passed() {
        // Out along x and back along y = 0.2: the way back passes near the start.
        let mut p = path(&[(0.0, 0.0), (3.0, 0.0), (3.0, 0.2), (0.0, 0.2)]);
        p.carrot(Point2::new(2.0, 0.0), 1.0);
        p.carrot(Point2::new(3.0, 0.1), 1.0);
        // Halfway back, as near the first leg as the way back: the carrot lies further back
        // along y = 0.2, not out along the first leg again.
        let c = p.carrot(Point2::new(1.5, 0.1), 1.0);
        assert!(near(c, 0.5, 0.2), "{c:?}");
    }

    #[test]
    fn a_long_first_segment_does_not_hide_the_next() {
        let mut p = path(&[(0.0, 0.0), (20.0, 0.0), (20.0, 20.0)]);
        for x in [5.0, 10.0, 15.0, 19.5] {
            p.carrot(Point2::new(x, 0.0), 3.0);
        }
        // Round the corner and up the second leg: the carrot moves up with the robot.
        let c = p.carrot(Point2::new(20.0, 5.0), 3.0);
        assert!(near(c, 20.0, 8.0), "{c:?}");
    }

    #[test]
    fn an_empty_or_broken_path_is_refused() {
        assert!(FollowedPath::new(&[]).is_err());
        assert!(FollowedPath::new(&[Point2::new(f64::NAN, 0.0)]).is_err());
        let long = vec![Point2::new(0.0, 0.0); MAX_PATH_POINTS + 1];
        assert!(FollowedPath::new(&long).is_err());
    }
}
