//! Two families of worlds beyond the paper's four scenarios, from a generator of their own, so
//! that a method can be measured on worlds nobody tuned it on:
//! - [`Family::Mixed`]: random compositions of the paper's vegetation (a block, rows, a
//!   corridor or clusters of sparse or dense grass 0.3-1.5 m tall, or a band across the whole
//!   way; bushes 0.1-0.5 m, trees, people), some with a free way around the grass and some
//!   where the grass is the only way. The paper's rule holds: no solid is buried in grass that
//!   hides it ([`World::buried`] is empty).
//! - [`Family::Occluded`]: the same compositions, but most worlds bury a solid: a bush in
//!   grass taller than itself, or (only in worlds with a free way, since no sensor can find a
//!   person hidden on the only way) a person in grass taller than the sensors.

use core::fmt;
use core::str::FromStr;

use vern_core::{Point2, Pose2};

use crate::geometry::Shape;
use crate::rng::SimRng;
use crate::world::{Bush, Grass, GrassDensity, Object, Person, Tree, World};

/// The highest of the default sensor mounts above the ground, m: the lidar's (0.9 m; the
/// camera's is 0.85 m). Grass taller than this hides a person from both.
pub const SENSOR_HEIGHT: f64 = 0.9;

/// Clearance of a free way from grass and solids, m: the planner's default circle footprint.
pub const FREE_WAY_CLEARANCE: f64 = 0.35;

/// How far a free way may stray sideways from the box spanned by start and goal, m.
pub const FREE_WAY_MARGIN: f64 = 8.0;

/// A family of generated worlds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    /// The paper's vegetation composed at random; nothing buried.
    Mixed,
    /// The same, most worlds with a solid buried in grass that hides it.
    Occluded,
}

/// A family name that is not `mixed` or `occluded`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown world family {0:?} (expected mixed or occluded)")]
pub struct ParseFamilyError(pub String);

impl FromStr for Family {
    type Err = ParseFamilyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "mixed" => Ok(Family::Mixed),
            "occluded" => Ok(Family::Occluded),
            other => Err(ParseFamilyError(other.to_owned())),
        }
    }
}

impl fmt::Display for Family {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How the grass of a world is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    Band,
    Block,
    Rows,
    Corridor,
    Clusters,
}

impl Family {
    /// Both families.
    pub const ALL: [Family; 2] = [Family::Mixed, Family::Occluded];

    /// `mixed` or `occluded`.
    pub fn name(self) -> &'static str {
        match self {
            Family::Mixed => "mixed",
            Family::Occluded => "occluded",
        }
    }

    /// The world of this family for `seed`: start at the origin facing +x, the goal 10 to
    /// 16 m away within 0.15 rad of straight ahead. The same seed gives the same world.
    ///
    /// # Examples
    /// ```
    /// use vern_sim::Family;
    /// let w = Family::Mixed.generate(3);
    /// assert!((10.0..=16.0).contains(&w.start_goal_distance()));
    /// assert!(w.buried(vern_sim::SENSOR_HEIGHT).is_empty());
    /// assert_eq!(w, Family::Mixed.generate(3));
    /// ```
    pub fn generate(self, seed: u64) -> World {
        let stream = 0xFA11 + u64::from(self == Family::Occluded);
        let mut rng = SimRng::stream(seed, stream);
        let dist = rng.uniform(10.0, 16.0);
        let bearing = rng.uniform(-0.15, 0.15);
        let goal = [dist * bearing.cos(), dist * bearing.sin()];
        let only_way = rng.chance(0.35);
        let layout = if only_way {
            Layout::Band
        } else {
            [
                Layout::Block,
                Layout::Rows,
                Layout::Corridor,
                Layout::Clusters,
            ][rng.below(4)]
        };
        let mut g = FamilyGen {
            world: World {
                name: format!("{}-seed-{seed}", self.name()),
                start: Pose2::new(0.0, 0.0, 0.0),
                goal: Point2::new(goal[0], goal[1]),
                objects: Vec::new(),
                look_seed: rng.next_u64(),
                sway: World::DEFAULT_SWAY,
                season: crate::Season::Summer,
            },
            rng,
        };
        g.grass(layout);
        g.trees();
        g.bushes();
        // Judged on the grass and the solids so far: the person placed last never stands on
        // the only way hidden, and a buried one only where the way is free.
        let detour = g.world.free_way(FREE_WAY_CLEARANCE, FREE_WAY_MARGIN);
        if self == Family::Occluded && g.rng.chance(0.85) {
            g.bury(detour);
        }
        if g.rng.chance(0.5) {
            g.person();
        }
        g.world
    }
}

impl World {
    /// The height of the tallest grass over `(x, y)`, m (0 on bare ground).
    pub fn grass_height_at(&self, x: f64, y: f64) -> f64 {
        self.objects
            .iter()
            .filter_map(|o| match o {
                Object::Grass(g) if g.shape.contains(x, y) => Some(g.height),
                _ => None,
            })
            .fold(0.0, f64::max)
    }

    /// The tallest grass over a disc at `at` of radius `r`: at its centre and at eight points
    /// 0.8 `r` out, m.
    pub fn tallest_grass_over(&self, at: [f64; 2], r: f64) -> f64 {
        (0..8)
            .map(|k| {
                let a = k as f64 * core::f64::consts::FRAC_PI_4;
                self.grass_height_at(at[0] + 0.8 * r * a.cos(), at[1] + 0.8 * r * a.sin())
            })
            .fold(self.grass_height_at(at[0], at[1]), f64::max)
    }

    /// `true` when the default lidar ([`LidarConfig::default`](crate::LidarConfig)) at the
    /// start meets the top of a solid `height` tall whose disc at `at` has radius `r`: its
    /// lowest ring comes down to that height before the disc's near rim. A robot that walked to its start
    /// would have seen what stands there; one placed at it sees nothing under its rings.
    ///
    /// # Examples
    /// ```
    /// let w = vern_sim::World::empty("open", [10.0, 0.0]);
    /// // From 0.9 m a ring 15 degrees down reaches 0.3 m about 2.2 m out.
    /// assert!(!w.seen_from_start([2.0, 0.0], 0.3, 0.3));
    /// assert!(w.seen_from_start([2.6, 0.0], 0.3, 0.3));
    /// ```
    pub fn seen_from_start(&self, at: [f64; 2], r: f64, height: f64) -> bool {
        let lidar = crate::LidarConfig::default();
        let mount = lidar.mount[2];
        let near = (at[0] - self.start.x).hypot(at[1] - self.start.y) - r;
        height >= mount || near * (-lidar.min_elevation).tan() >= mount - height
    }

    /// The indices of the solids that the grass around them hides: a bush with grass taller
    /// than itself over its centre or its rim, a person with grass taller than `sensor_height`
    /// over their footprint. Trees tower above any grass.
    pub fn buried(&self, sensor_height: f64) -> Vec<usize> {
        self.objects
            .iter()
            .enumerate()
            .filter(|(_, o)| match o {
                Object::Bush(b) => self.tallest_grass_over(b.at, b.radius) > b.height,
                Object::Person(p) => self.tallest_grass_over(p.at, p.radius) > sensor_height,
                _ => false,
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// `true` when a path from the start to the goal keeps `clearance` from every grass patch
    /// and solid without leaving the box spanned by start and goal grown by `margin` (checked
    /// on a 0.1 m grid): the grass can be walked around.
    pub fn free_way(&self, clearance: f64, margin: f64) -> bool {
        const RES: f64 = 0.1;
        let (s, g) = ([self.start.x, self.start.y], [self.goal.x, self.goal.y]);
        let x0 = s[0].min(g[0]) - margin;
        let y0 = s[1].min(g[1]) - margin;
        let w = ((s[0].max(g[0]) + margin - x0) / RES).ceil() as usize + 1;
        let h = ((s[1].max(g[1]) + margin - y0) / RES).ceil() as usize + 1;
        let centre = |i: usize, j: usize| [x0 + i as f64 * RES, y0 + j as f64 * RES];
        let solids: Vec<([f64; 2], f64)> = self
            .objects
            .iter()
            .filter_map(Object::solid_footprint)
            .collect();
        let ring: Vec<[f64; 2]> = (0..8)
            .map(|k| {
                let a = k as f64 * core::f64::consts::FRAC_PI_4;
                [clearance * a.cos(), clearance * a.sin()]
            })
            .collect();
        let free = |p: [f64; 2]| {
            self.grass_height_at(p[0], p[1]) == 0.0
                && ring
                    .iter()
                    .all(|d| self.grass_height_at(p[0] + d[0], p[1] + d[1]) == 0.0)
                && solids
                    .iter()
                    .all(|(c, r)| (p[0] - c[0]).hypot(p[1] - c[1]) > r + clearance)
        };
        let cell = |p: [f64; 2]| {
            (
                ((p[0] - x0) / RES).round() as usize,
                ((p[1] - y0) / RES).round() as usize,
            )
        };
        let (start, goal) = (cell(s), cell(g));
        let mut seen = vec![false; w * h];
        let mut queue = std::collections::VecDeque::from([start]);
        seen[start.1 * w + start.0] = true;
        while let Some((i, j)) = queue.pop_front() {
            if (i, j) == goal {
                return true;
            }
            let next = [
                (i.wrapping_sub(1), j),
                (i + 1, j),
                (i, j.wrapping_sub(1)),
                (i, j + 1),
            ];
            for (a, b) in next {
                if a < w && b < h && !seen[b * w + a] {
                    seen[b * w + a] = true;
                    if free(centre(a, b)) {
                        queue.push_back((a, b));
                    }
                }
            }
        }
        false
    }
}

struct FamilyGen {
    world: World,
    rng: SimRng,
}

impl FamilyGen {
    fn goal(&self) -> [f64; 2] {
        [self.world.goal.x, self.world.goal.y]
    }

    /// A point `t` of the way along the straight line, `off` metres to its left.
    fn along(&self, t: f64, off: f64) -> [f64; 2] {
        let g = self.goal();
        let d = g[0].hypot(g[1]);
        let (ux, uy) = (g[0] / d, g[1] / d);
        [g[0] * t - uy * off, g[1] * t + ux * off]
    }

    fn density(&mut self) -> GrassDensity {
        if self.rng.chance(0.6) {
            GrassDensity::Dense
        } else {
            GrassDensity::Sparse
        }
    }

    fn push_grass(&mut self, shape: Shape) {
        let density = self.density();
        let height = self.rng.uniform(0.3, 1.5);
        self.world.objects.push(Object::Grass(Grass {
            density,
            height,
            shape,
        }));
    }

    /// An ellipse along the way at `t` and `off`, semi-axes `along` x `across`.
    fn ellipse(&mut self, t: f64, off: f64, along: f64, across: f64) {
        let g = self.goal();
        let at = self.along(t, off);
        let yaw = g[1].atan2(g[0]);
        self.push_grass(Shape::Ellipse {
            at,
            radii: [along, across],
            yaw,
        });
    }

    fn grass(&mut self, layout: Layout) {
        let d = self.world.start_goal_distance();
        match layout {
            Layout::Band => {
                // Across the whole way, well past the free-way margin on both sides.
                let t = self.rng.uniform(0.35, 0.65);
                let half = self.rng.uniform(0.75, 2.0) / d;
                let span = FREE_WAY_MARGIN + 6.0;
                let corners = [
                    self.along(t - half, -span),
                    self.along(t + half, -span),
                    self.along(t + half, span),
                    self.along(t - half, span),
                ];
                self.push_grass(Shape::Polygon(corners.to_vec()));
            }
            Layout::Block => {
                let t = self.rng.uniform(0.35, 0.65);
                let (along, across) = (self.rng.uniform(1.0, 3.0), self.rng.uniform(1.0, 3.5));
                let off = self.rng.uniform(-1.0, 1.0);
                self.ellipse(t, off, along, across);
            }
            Layout::Rows => {
                let n = 2 + self.rng.below(3);
                let spacing = self.rng.uniform(1.6, 2.6);
                let first = -(n as f64 - 1.0) * spacing / 2.0 + self.rng.uniform(-0.5, 0.5);
                for k in 0..n {
                    let t = self.rng.uniform(0.4, 0.6);
                    let (along, across) = (self.rng.uniform(2.0, 4.0), self.rng.uniform(0.3, 0.6));
                    self.ellipse(t, first + k as f64 * spacing, along, across);
                }
            }
            Layout::Corridor => {
                let gap = self.rng.uniform(0.9, 1.6);
                for side in [-1.0, 1.0] {
                    let across = self.rng.uniform(0.5, 1.2);
                    let along = 0.3 * d * self.rng.uniform(0.8, 1.2);
                    let t = self.rng.uniform(0.4, 0.6);
                    self.ellipse(t, side * (gap + across), along, across);
                }
            }
            Layout::Clusters => {
                for _ in 0..3 + self.rng.below(4) {
                    let t = self.rng.uniform(0.2, 0.8);
                    let off = self.rng.uniform(-3.0, 3.0);
                    let r = self.rng.uniform(0.6, 1.6);
                    let across = r * self.rng.uniform(0.7, 1.0);
                    self.ellipse(t, off, r, across);
                }
            }
        }
    }

    /// `true` when a solid disc at `at` of radius `r` keeps `gap` from every solid and
    /// 1.2 m from the start and the goal.
    fn free(&self, at: [f64; 2], r: f64, gap: f64) -> bool {
        self.world.room_for(at, r, gap)
    }

    /// A point near the way: `t` along it, up to `spread` to either side.
    fn near_way(&mut self, spread: f64) -> [f64; 2] {
        let t = self.rng.uniform(0.1, 0.9);
        let off = self.rng.uniform(-spread, spread);
        self.along(t, off)
    }

    /// Trees anywhere near the way, in grass or not (their trunks tower above it).
    fn trees(&mut self) {
        for _ in 0..2 + self.rng.below(5) {
            for _ in 0..50 {
                let at = self.near_way(6.0);
                let height = self.rng.uniform(3.5, 9.0);
                let trunk_radius = self.rng.uniform(0.12, 0.32);
                if self.free(at, trunk_radius, 1.8) {
                    self.world.objects.push(Object::Tree(Tree {
                        at,
                        trunk_radius,
                        canopy_radius: self.rng.uniform(1.0, 2.4),
                        height,
                        canopy_base: Tree::default_canopy_base(height),
                    }));
                    break;
                }
            }
        }
    }

    /// Bushes beside the grass or in grass lower than themselves.
    fn bushes(&mut self) {
        for _ in 0..1 + self.rng.below(5) {
            for _ in 0..50 {
                let at = self.near_way(4.0);
                let bush = Bush {
                    at,
                    radius: self.rng.uniform(0.3, 0.6),
                    height: self.rng.uniform(0.1, 0.5),
                };
                if self.free(at, bush.radius, 1.3)
                    && !self.hides_bush(&bush)
                    && self.world.seen_from_start(at, bush.radius, bush.height)
                {
                    self.world.objects.push(Object::Bush(bush));
                    break;
                }
            }
        }
    }

    fn hides_bush(&self, b: &Bush) -> bool {
        self.world.tallest_grass_over(b.at, b.radius) > b.height
    }

    /// A person standing beside the grass or in grass lower than the sensors.
    fn person(&mut self) {
        for _ in 0..100 {
            let at = self.near_way(2.5);
            let p = Person {
                at,
                height: self.rng.uniform(1.6, 1.85),
                radius: 0.25,
            };
            let hidden = self.world.tallest_grass_over(at, p.radius) > SENSOR_HEIGHT;
            if self.free(at, p.radius, 1.4) && !hidden {
                self.world.objects.push(Object::Person(p));
                return;
            }
        }
    }

    /// Buries a solid: a person in grass taller than the sensors where the grass can be
    /// walked around (`detour`) and half the time, else a bush in grass taller than itself.
    /// The grass it stands in is made tall enough where it is not.
    fn bury(&mut self, detour: bool) {
        let patches: Vec<usize> = (0..self.world.objects.len())
            .filter(|&i| matches!(self.world.objects[i], Object::Grass(_)))
            .collect();
        if patches.is_empty() {
            return;
        }
        let i = patches[self.rng.below(patches.len())];
        let person = detour && self.rng.chance(0.5);
        let min_height = if person { SENSOR_HEIGHT + 0.3 } else { 0.5 };
        let shape = match &mut self.world.objects[i] {
            Object::Grass(g) => {
                if g.height < min_height {
                    g.height = min_height + self.rng.uniform(0.0, 1.5 - min_height);
                }
                g.shape.clone()
            }
            _ => return,
        };
        let (c, r) = shape.bounding_circle();
        for _ in 0..200 {
            let a = self.rng.uniform(0.0, core::f64::consts::TAU);
            let q = r * self.rng.uniform(0.0, 1.0).sqrt();
            let at = [c[0] + q * a.cos(), c[1] + q * a.sin()];
            if !shape.contains(at[0], at[1]) {
                continue;
            }
            let grass = self.world.grass_height_at(at[0], at[1]);
            let solid = if person {
                Object::Person(Person {
                    at,
                    height: self.rng.uniform(1.6, 1.85),
                    radius: 0.25,
                })
            } else {
                Object::Bush(Bush {
                    at,
                    radius: self.rng.uniform(0.3, 0.5),
                    height: self.rng.uniform(0.1, (grass - 0.1).clamp(0.1, 0.5)),
                })
            };
            let (_, sr) = solid.solid_footprint().unwrap_or((at, 0.3));
            let (_, _, top) = solid.bounds();
            if self.free(at, sr, 1.3) && self.world.seen_from_start(at, sr, top) {
                self.world.objects.push(solid);
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back() {
        for f in Family::ALL {
            assert_eq!(f.name().parse::<Family>(), Ok(f));
        }
        assert!("dense".parse::<Family>().is_err());
    }

    #[test]
    fn sensor_height_is_the_highest_default_mount() {
        let lidar = crate::LidarConfig::default().mount[2];
        let camera = crate::CameraConfig::default().position[2];
        assert_eq!(SENSOR_HEIGHT, lidar.max(camera));
    }

    #[test]
    fn mixed_worlds_bury_nothing_over_200_seeds_and_both_kinds_of_way_occur() {
        let (mut detours, mut only_ways) = (0, 0);
        for seed in 0..200 {
            let w = Family::Mixed.generate(seed);
            let d = w.start_goal_distance();
            assert!((10.0..=16.0).contains(&d), "seed {seed}: {d}");
            assert!(
                w.buried(SENSOR_HEIGHT).is_empty(),
                "seed {seed}: {:?}",
                w.buried(SENSOR_HEIGHT)
            );
            for o in &w.objects {
                if let Object::Bush(b) = o {
                    assert!(
                        w.seen_from_start(b.at, b.radius, b.height),
                        "seed {seed}: {b:?}"
                    );
                }
            }
            if w.free_way(FREE_WAY_CLEARANCE, FREE_WAY_MARGIN) {
                detours += 1;
            } else {
                only_ways += 1;
            }
        }
        assert!(
            detours >= 60 && only_ways >= 40,
            "{detours} with a free way, {only_ways} without"
        );
    }

    #[test]
    fn most_occluded_worlds_bury_a_solid_and_a_person_only_beside_a_free_way() {
        let mut buried = 0;
        for seed in 0..200 {
            let w = Family::Occluded.generate(seed);
            let hidden = w.buried(SENSOR_HEIGHT);
            buried += usize::from(!hidden.is_empty());
            let person = hidden
                .iter()
                .any(|&i| matches!(w.objects[i], Object::Person(_)));
            if person {
                // The person's own footprint is not grass, so the way is judged without them.
                let mut without = w.clone();
                without.objects.retain(|o| !matches!(o, Object::Person(_)));
                assert!(
                    without.free_way(FREE_WAY_CLEARANCE, FREE_WAY_MARGIN),
                    "seed {seed}: a person hidden on the only way"
                );
            }
        }
        assert!(
            buried >= 140,
            "only {buried} of 200 occluded worlds bury a solid"
        );
    }

    #[test]
    fn free_way_sees_a_band_across_the_way_and_a_gap_in_it() {
        let mut w = World::empty("band", [12.0, 0.0]);
        let band = |y0: f64, y1: f64| {
            Object::Grass(Grass {
                density: GrassDensity::Dense,
                height: 1.0,
                shape: Shape::Polygon(vec![[5.0, y0], [7.0, y0], [7.0, y1], [5.0, y1]]),
            })
        };
        w.objects.push(band(-20.0, 20.0));
        assert!(!w.free_way(0.35, 8.0));
        w.objects[0] = band(-20.0, -0.6);
        w.objects.push(band(0.6, 20.0));
        assert!(
            w.free_way(0.35, 8.0),
            "a 1.2 m gap passes a 0.35 m clearance"
        );
        w.objects.push(Object::Bush(Bush {
            at: [6.0, 0.0],
            radius: 0.3,
            height: 0.4,
        }));
        assert!(!w.free_way(0.35, 8.0), "a bush closes the gap");
    }

    #[test]
    fn buried_knows_bushes_under_taller_grass_and_people_under_grass_above_the_sensors() {
        let mut w = World::empty("b", [10.0, 0.0]);
        w.objects.push(Object::Grass(Grass {
            density: GrassDensity::Dense,
            height: 1.0,
            shape: Shape::Circle {
                at: [5.0, 0.0],
                radius: 2.0,
            },
        }));
        w.objects.push(Object::Bush(Bush {
            at: [5.0, 0.0],
            radius: 0.4,
            height: 0.4,
        }));
        w.objects.push(Object::Person(Person {
            at: [5.5, 1.0],
            height: 1.7,
            radius: 0.25,
        }));
        w.objects.push(Object::Bush(Bush {
            at: [9.0, 3.0],
            radius: 0.4,
            height: 0.4,
        }));
        assert_eq!(w.buried(SENSOR_HEIGHT), vec![1, 2]);
        assert_eq!(
            w.buried(1.2),
            vec![1],
            "grass lower than the sensors hides no person"
        );
    }
}
