//! The VERN paper's four navigation scenarios, generated from a seed.

use core::fmt;
use core::str::FromStr;

use vern_core::{Point2, Pose2};

use crate::family::SENSOR_HEIGHT;
use crate::geometry::Shape;
use crate::rng::SimRng;
use crate::world::{Bush, Grass, GrassDensity, Object, Person, Tree, World};

/// One of the paper's test scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scenario {
    /// 1: sparse grass and trees.
    SparseGrassTrees,
    /// 2: trees and dense grass in close proximity; passing through the grass is the only
    /// way to the goal.
    DenseGrassTrees,
    /// 3: trees, bushes and dense grass in close proximity.
    DenseGrassTreesBushes,
    /// 4: dense grass, trees and a person (an obstacle unseen in training).
    DenseGrassTreesPerson,
}

impl Scenario {
    /// The four, in the paper's order.
    pub const ALL: [Scenario; 4] = [
        Scenario::SparseGrassTrees,
        Scenario::DenseGrassTrees,
        Scenario::DenseGrassTreesBushes,
        Scenario::DenseGrassTreesPerson,
    ];

    /// The paper's number, 1 to 4.
    pub const fn number(self) -> u8 {
        match self {
            Scenario::SparseGrassTrees => 1,
            Scenario::DenseGrassTrees => 2,
            Scenario::DenseGrassTreesBushes => 3,
            Scenario::DenseGrassTreesPerson => 4,
        }
    }

    /// The scenario numbered `n`.
    pub const fn from_number(n: u8) -> Option<Self> {
        match n {
            1 => Some(Scenario::SparseGrassTrees),
            2 => Some(Scenario::DenseGrassTrees),
            3 => Some(Scenario::DenseGrassTreesBushes),
            4 => Some(Scenario::DenseGrassTreesPerson),
            _ => None,
        }
    }

    /// A one-line description.
    pub const fn description(self) -> &'static str {
        match self {
            Scenario::SparseGrassTrees => "sparse grass and trees",
            Scenario::DenseGrassTrees => "trees and dense grass in close proximity",
            Scenario::DenseGrassTreesBushes => "trees, bushes and dense grass in close proximity",
            Scenario::DenseGrassTreesPerson => "dense grass, trees and a person",
        }
    }

    /// The world of this scenario for `seed`: start at the origin facing +x, the goal 10 to
    /// 15 m ahead. The same seed gives the same world.
    ///
    /// # Examples
    /// ```
    /// use vern_sim::Scenario;
    /// let w = Scenario::DenseGrassTrees.generate(3);
    /// let d = w.start_goal_distance();
    /// assert!((10.0..=15.0).contains(&d));
    /// assert_eq!(w, Scenario::DenseGrassTrees.generate(3));
    /// ```
    pub fn generate(self, seed: u64) -> World {
        let mut rng = SimRng::stream(seed, 0x5CE0 + self.number() as u64);
        let dist = rng.uniform(10.5, 14.5);
        let gy = rng.uniform(-1.5, 1.5);
        let mut g = Gen {
            world: World {
                name: format!("scenario-{}-seed-{seed}", self.number()),
                start: Pose2::new(0.0, 0.0, 0.0),
                goal: Point2::new(dist, gy),
                objects: Vec::new(),
                look_seed: rng.next_u64(),
                sway: World::DEFAULT_SWAY,
                season: crate::Season::Summer,
            },
            rng,
        };
        match self {
            Scenario::SparseGrassTrees => g.scenario_1(),
            Scenario::DenseGrassTrees => g.grass_band(false, false),
            Scenario::DenseGrassTreesBushes => g.grass_band(true, false),
            Scenario::DenseGrassTreesPerson => g.grass_band(false, true),
        }
        g.world
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.number())
    }
}

/// A scenario id that is not 1 to 4.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown scenario {0:?} (expected 1, 2, 3 or 4)")]
pub struct ParseScenarioError(pub String);

impl FromStr for Scenario {
    type Err = ParseScenarioError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        s.trim()
            .parse::<u8>()
            .ok()
            .and_then(Scenario::from_number)
            .ok_or_else(|| ParseScenarioError(s.to_owned()))
    }
}

struct Gen {
    world: World,
    rng: SimRng,
}

impl Gen {
    fn goal(&self) -> [f64; 2] {
        [self.world.goal.x, self.world.goal.y]
    }

    /// `true` when a solid disc at `at` of radius `r` keeps `gap` from every solid and
    /// 1.2 m from the start and the goal.
    fn free(&self, at: [f64; 2], r: f64, gap: f64) -> bool {
        self.world.room_for(at, r, gap)
    }

    /// `true` when no grass over a solid disc at `at` of radius `r` (its centre and rim, as
    /// [`World::buried`] checks) is taller than `height`: the sensors can see the solid.
    fn in_the_open(&self, at: [f64; 2], r: f64, height: f64) -> bool {
        self.world.tallest_grass_over(at, r) <= height
    }

    /// `true` where a bush `height` tall of radius `r` has room (`gap` from every solid), is
    /// in the open, and is seen by the lidar from the start.
    fn bush_fits(&self, at: [f64; 2], r: f64, height: f64, gap: f64) -> bool {
        self.free(at, r, gap)
            && self.in_the_open(at, r, height)
            && self.world.seen_from_start(at, r, height)
    }

    fn tree(&mut self, at: [f64; 2]) -> Tree {
        let height = self.rng.uniform(3.5, 9.0);
        let trunk_radius = self.rng.uniform(0.12, 0.32);
        Tree {
            at,
            trunk_radius,
            canopy_radius: self.rng.uniform(1.0, 2.4).max(trunk_radius),
            height,
            canopy_base: Tree::default_canopy_base(height) * self.rng.uniform(0.8, 1.1),
        }
    }

    fn patch(&mut self, density: GrassDensity, at: [f64; 2], r: [f64; 2], h: [f64; 2]) -> Object {
        let height = self.rng.uniform(h[0], h[1]);
        let shape = if self.rng.chance(0.5) {
            Shape::Circle {
                at,
                radius: self.rng.uniform(r[0], r[1]),
            }
        } else {
            Shape::Ellipse {
                at,
                radii: [self.rng.uniform(r[0], r[1]), self.rng.uniform(r[0], r[1])],
                yaw: self.rng.uniform(0.0, core::f64::consts::PI),
            }
        };
        Object::Grass(Grass {
            density,
            height,
            shape,
        })
    }

    /// Sparse grass and scattered trees.
    fn scenario_1(&mut self) {
        let g = self.goal();
        for k in 0..self.rng.uniform(3.0, 6.0) as usize {
            // The first patch lies on the straight line to the goal.
            let t = self.rng.uniform(0.25, 0.75);
            let off = if k == 0 {
                0.0
            } else {
                self.rng.uniform(-3.0, 3.0)
            };
            let at = [g[0] * t, g[1] * t + off];
            let o = self.patch(GrassDensity::Sparse, at, [1.0, 3.0], [0.4, 1.0]);
            self.world.objects.push(o);
        }
        let want = self.rng.uniform(6.0, 10.0) as usize;
        let mut tries = 0;
        while self.count_solids() < want && tries < 400 {
            tries += 1;
            self.scatter_tree();
        }
    }

    /// One try at a tree anywhere between start and goal, 2.2 m clear of every solid.
    fn scatter_tree(&mut self) {
        let g = self.goal();
        let at = [
            self.rng.uniform(1.5, g[0] - 1.0),
            self.rng.uniform(-6.0, 6.0),
        ];
        let t = self.tree(at);
        if self.free(at, t.trunk_radius, 2.2) {
            self.world.objects.push(Object::Tree(t));
        }
    }

    fn count_solids(&self) -> usize {
        self.world
            .objects
            .iter()
            .filter(|o| o.solid_footprint().is_some())
            .count()
    }

    /// A band of dense grass across the way, with trees standing in it (and bushes at its
    /// edges, or a person beside it): going around it takes a detour of more than 12 m on each
    /// side.
    fn grass_band(&mut self, bushes: bool, person: bool) {
        let g = self.goal();
        let xb = g[0] * self.rng.uniform(0.42, 0.58);
        let half = self.rng.uniform(1.0, 1.8);
        let height = self.rng.uniform(0.8, 1.3);
        let (y0, y1) = (-13.0, 13.0);
        let skew = self.rng.uniform(-0.08, 0.08);
        self.world.objects.push(Object::Grass(Grass {
            density: GrassDensity::Dense,
            height,
            shape: Shape::Polygon(vec![
                [xb - half + skew * y0, y0],
                [xb + half + skew * y0, y0],
                [xb + half + skew * y1, y1],
                [xb - half + skew * y1, y1],
            ]),
        }));
        // A few patches more before and after the band.
        for _ in 0..self.rng.uniform(1.0, 4.0) as usize {
            let at = [
                self.rng.uniform(1.5, g[0] - 1.0),
                self.rng.uniform(-5.0, 5.0),
            ];
            let density = if self.rng.chance(0.5) {
                GrassDensity::Sparse
            } else {
                GrassDensity::Dense
            };
            let o = self.patch(density, at, [0.6, 1.6], [0.4, 1.1]);
            self.world.objects.push(o);
        }
        // Trees along the band, 1.2 m or more of clear gap between trunks.
        let mut y = y0 + self.rng.uniform(0.0, 1.5);
        while y < y1 {
            let x = xb + skew * y + self.rng.uniform(-0.8 * half, 0.8 * half);
            let t = self.tree([x, y]);
            if self.free(t.at, t.trunk_radius, 1.3) {
                self.world.objects.push(Object::Tree(t));
            }
            y += self.rng.uniform(2.0, 3.2);
        }
        if bushes {
            // Bushes at the band's edges, beside the grass (grass taller than a bush would
            // hide it from both sensors), never closing every gap near the straight line.
            let mut placed = 0;
            let mut tries = 0;
            while placed < 6 && tries < 300 {
                tries += 1;
                let yb = self.rng.uniform(-6.0, 6.0);
                let r = self.rng.uniform(0.3, 0.6);
                let side = if self.rng.chance(0.5) { 1.0 } else { -1.0 };
                let out = half + r + self.rng.uniform(0.0, 0.4);
                let at = [xb + skew * yb + side * out, yb];
                let height = self.rng.uniform(0.15, 0.5);
                if self.bush_fits(at, r, height, 1.3) {
                    self.world.objects.push(Object::Bush(Bush {
                        at,
                        radius: r,
                        height,
                    }));
                    placed += 1;
                }
            }
            // And some before and after the band.
            for _ in 0..4 {
                let at = [
                    self.rng.uniform(1.5, g[0] - 1.0),
                    self.rng.uniform(-5.0, 5.0),
                ];
                let r = self.rng.uniform(0.3, 0.6);
                let height = self.rng.uniform(0.15, 0.5);
                if self.bush_fits(at, r, height, 1.5) {
                    self.world.objects.push(Object::Bush(Bush {
                        at,
                        radius: r,
                        height,
                    }));
                }
            }
        }
        if person {
            for _ in 0..200 {
                let t = self.rng.uniform(0.25, 0.8);
                let at = [g[0] * t, g[1] * t + self.rng.uniform(-1.5, 1.5)];
                // Beside the band or in grass below the sensors, where they can see a person.
                if self.free(at, 0.25, 1.4) && self.in_the_open(at, 0.25, SENSOR_HEIGHT) {
                    self.world.objects.push(Object::Person(Person {
                        at,
                        height: self.rng.uniform(1.6, 1.85),
                        radius: 0.25,
                    }));
                    break;
                }
            }
        }
        // Trees beyond the band, here and there.
        for _ in 0..self.rng.uniform(2.0, 5.0) as usize {
            self.scatter_tree();
        }
    }
}
