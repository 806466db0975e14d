//! The world: flat ground, grass patches, bushes, trees and people, each with its true class.

use vern_core::{Frame, Point2, Pose2, VegetationClass};

use crate::geometry::Shape;

/// The simulator's fixed world frame (REP-103, z up). A world file's coordinates are in it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct WorldFrame;

impl Frame for WorldFrame {
    const NAME: &'static str = "world";
}

/// How dense a grass patch is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GrassDensity {
    /// Thin, sparse blades: the ground shows between them.
    Sparse,
    /// Dense blades: they hide the ground, scatter most lidar rays, slow and can entrap.
    Dense,
}

impl GrassDensity {
    /// The name in world files: `"sparse"` or `"dense"`.
    pub const fn name(self) -> &'static str {
        match self {
            GrassDensity::Sparse => "sparse",
            GrassDensity::Dense => "dense",
        }
    }

    /// The vegetation class of grass of this density.
    pub const fn class(self) -> VegetationClass {
        match self {
            GrassDensity::Sparse => VegetationClass::SparseGrass,
            GrassDensity::Dense => VegetationClass::DenseGrass,
        }
    }

    /// The mean free path of a horizontal ray at half the grass's height, m: how far a lidar
    /// ray or a camera pixel sees into grass of this density before it meets a blade (sparse
    /// 0.8, dense 0.25). The blades' lattice is sized to give it.
    pub const fn mean_free_path(self) -> f64 {
        match self {
            GrassDensity::Sparse => 0.8,
            GrassDensity::Dense => 0.25,
        }
    }
}

/// A tree: a vertical trunk and a canopy (a spheroid from `canopy_base` to `height`).
#[derive(Clone, Debug, PartialEq)]
pub struct Tree {
    /// Trunk centre, m.
    pub at: [f64; 2],
    /// Trunk radius, m.
    pub trunk_radius: f64,
    /// Canopy radius, m (at least the trunk's).
    pub canopy_radius: f64,
    /// Total height, m (more than 2).
    pub height: f64,
    /// Height of the canopy's lowest point, m (optional in files; default
    /// [`Tree::default_canopy_base`]).
    pub canopy_base: f64,
}

impl Tree {
    /// The canopy base of a tree of `height` when a file gives none: 45 % of the height, at
    /// least 1.8 m.
    pub fn default_canopy_base(height: f64) -> f64 {
        (0.45 * height).max(1.8)
    }
}

/// A bush: a leafy dome (half a spheroid) of `radius` and `height`.
#[derive(Clone, Debug, PartialEq)]
pub struct Bush {
    /// Centre, m.
    pub at: [f64; 2],
    /// Radius at the ground, m.
    pub radius: f64,
    /// Height, m (0.1 to 0.5).
    pub height: f64,
}

/// A patch of tall grass.
#[derive(Clone, Debug, PartialEq)]
pub struct Grass {
    /// Sparse or dense.
    pub density: GrassDensity,
    /// Blade height, m (0.3 to 1.5).
    pub height: f64,
    /// The patch's footprint.
    pub shape: Shape,
}

/// A standing person, an obstacle of no vegetation class (unseen in training).
#[derive(Clone, Debug, PartialEq)]
pub struct Person {
    /// Centre, m.
    pub at: [f64; 2],
    /// Height, m (default 1.7).
    pub height: f64,
    /// Body radius, m (optional in files; default 0.25).
    pub radius: f64,
}

/// One object of a world.
#[derive(Clone, Debug, PartialEq)]
pub enum Object {
    /// A tree.
    Tree(Tree),
    /// A bush.
    Bush(Bush),
    /// A grass patch.
    Grass(Grass),
    /// A person.
    Person(Person),
}

/// What a sensor ray or a pixel sees: the true kind of a surface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Surface {
    /// Nothing (above the horizon).
    Sky,
    /// Bare ground.
    Ground,
    /// Sparse grass, or the ground between its blades.
    SparseGrass,
    /// Dense grass, or the ground between its blades.
    DenseGrass,
    /// A bush.
    Bush,
    /// A tree's trunk or canopy.
    Tree,
    /// A person.
    Person,
}

impl Surface {
    /// Number of surfaces.
    pub const COUNT: usize = 7;

    /// Every surface, in index order.
    pub const ALL: [Surface; Surface::COUNT] = [
        Surface::Sky,
        Surface::Ground,
        Surface::SparseGrass,
        Surface::DenseGrass,
        Surface::Bush,
        Surface::Tree,
        Surface::Person,
    ];

    /// Zero-based index.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The vegetation class of this surface, if it has one.
    pub const fn class(self) -> Option<VegetationClass> {
        match self {
            Surface::SparseGrass => Some(VegetationClass::SparseGrass),
            Surface::DenseGrass => Some(VegetationClass::DenseGrass),
            Surface::Bush => Some(VegetationClass::Bush),
            Surface::Tree => Some(VegetationClass::Tree),
            _ => None,
        }
    }

    /// `true` for what the robot must not touch: bushes, trees and people.
    pub const fn is_non_pliable(self) -> bool {
        matches!(self, Surface::Bush | Surface::Tree | Surface::Person)
    }
}

impl Object {
    /// The `kind` of the object in world files: `tree`, `bush`, `grass` or `person`.
    pub const fn kind(&self) -> &'static str {
        match self {
            Object::Tree(_) => "tree",
            Object::Bush(_) => "bush",
            Object::Grass(_) => "grass",
            Object::Person(_) => "person",
        }
    }

    /// The surface a sensor sees on it.
    pub fn surface(&self) -> Surface {
        match self {
            Object::Tree(_) => Surface::Tree,
            Object::Bush(_) => Surface::Bush,
            Object::Grass(g) => match g.density {
                GrassDensity::Sparse => Surface::SparseGrass,
                GrassDensity::Dense => Surface::DenseGrass,
            },
            Object::Person(_) => Surface::Person,
        }
    }

    /// The object's true vegetation class (`None` for a person).
    pub fn class(&self) -> Option<VegetationClass> {
        self.surface().class()
    }

    /// The disc `(centre, radius)` on the ground that the robot collides with, for solid
    /// objects (a tree's trunk, a bush, a person); `None` for grass.
    pub fn solid_footprint(&self) -> Option<([f64; 2], f64)> {
        match self {
            Object::Tree(t) => Some((t.at, t.trunk_radius)),
            Object::Bush(b) => Some((b.at, b.radius)),
            Object::Person(p) => Some((p.at, p.radius)),
            Object::Grass(_) => None,
        }
    }

    /// A circle on the ground that contains everything of the object, and its top, m.
    pub fn bounds(&self) -> ([f64; 2], f64, f64) {
        match self {
            Object::Tree(t) => (t.at, t.canopy_radius.max(t.trunk_radius), t.height),
            Object::Bush(b) => (b.at, b.radius, b.height),
            Object::Person(p) => (p.at, p.radius, p.height),
            Object::Grass(g) => {
                let (c, r) = g.shape.bounding_circle();
                (c, r, g.height)
            }
        }
    }
}

/// The grass under a point of the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrassCover {
    /// Its density (dense where patches of both kinds overlap).
    pub density: GrassDensity,
    /// Its height, m (the tallest of overlapping patches of that density).
    pub height: f64,
}

/// A world: a start pose, a goal and the objects on flat ground, in [`WorldFrame`].
///
/// Worlds load from and save to JSON; see the [crate docs](crate#world-files) for the
/// format.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// A name (a scenario's, or a file's).
    pub name: String,
    /// The robot's start pose.
    pub start: Pose2<WorldFrame>,
    /// The goal.
    pub goal: Point2<WorldFrame>,
    /// The objects.
    pub objects: Vec<Object>,
    /// A seed for the looks of the world (the texture of each object) and for where each
    /// grass patch's blades stand. Optional in files; default 0.
    pub look_seed: u64,
    /// How far the wind leans the tips of the grass, m: each sensor frame catches every tuft
    /// at its own point of a swing of up to this much. Optional in files; default
    /// [`World::DEFAULT_SWAY`].
    pub sway: f64,
    /// How the vegetation looks to the camera; the shapes, and so the lidar, are the same in
    /// every season. Optional in files; default [`Season::Summer`].
    pub season: Season,
}

/// The look of a world's vegetation through the year: the grass's and the leaves' colours
/// change, the classes' shapes do not. The committed classifier weights were trained on
/// summer only, so another season is a field that looks like nothing they saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Season {
    /// Green grass with some straw, green leaves: the look of every dataset so far.
    #[default]
    Summer,
    /// Grass gone to straw and rust, leaves yellow, orange and red, fallen leaves on the
    /// ground.
    Autumn,
}

impl Season {
    /// Every season.
    pub const ALL: [Season; 2] = [Season::Summer, Season::Autumn];

    /// Its name in world files and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Season::Summer => "summer",
            Season::Autumn => "autumn",
        }
    }
}

impl core::fmt::Display for Season {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::str::FromStr for Season {
    type Err = String;

    fn from_str(s: &str) -> core::result::Result<Self, String> {
        Season::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("{s:?} is no season (summer, autumn)"))
    }
}

impl World {
    /// An empty world named `name`, start at the origin facing +x, goal at `goal`.
    pub fn empty(name: impl Into<String>, goal: [f64; 2]) -> Self {
        Self {
            name: name.into(),
            start: Pose2::new(0.0, 0.0, 0.0),
            goal: Point2::new(goal[0], goal[1]),
            objects: Vec::new(),
            look_seed: 0,
            sway: Self::DEFAULT_SWAY,
            season: Season::Summer,
        }
    }

    /// The default sway, m: a light breeze moves grass tips a few centimetres.
    pub const DEFAULT_SWAY: f64 = 0.03;

    /// The largest sway a world may have, m.
    pub const MAX_SWAY: f64 = 0.2;

    /// `true` when a solid disc at `at` of radius `r` would keep `gap` from every solid and
    /// 1.2 m from the origin (where the generators start the robot) and the goal: the
    /// generators' test for room to place a solid.
    pub(crate) fn room_for(&self, at: [f64; 2], r: f64, gap: f64) -> bool {
        let g = [self.goal.x, self.goal.y];
        if at[0].hypot(at[1]) < r + 1.2 || (at[0] - g[0]).hypot(at[1] - g[1]) < r + 1.2 {
            return false;
        }
        self.objects.iter().all(|o| match o.solid_footprint() {
            Some((c, rc)) => (at[0] - c[0]).hypot(at[1] - c[1]) >= r + rc + gap,
            None => true,
        })
    }

    /// The straight-line distance from start to goal, m.
    pub fn start_goal_distance(&self) -> f64 {
        self.start.position().distance(self.goal)
    }

    /// The grass under `(x, y)`, if any: dense wins over sparse, then the taller.
    pub fn grass_at(&self, x: f64, y: f64) -> Option<GrassCover> {
        let mut best: Option<GrassCover> = None;
        for o in &self.objects {
            if let Object::Grass(g) = o {
                if !g.shape.contains(x, y) {
                    continue;
                }
                let better = match best {
                    None => true,
                    Some(b) => {
                        (g.density == GrassDensity::Dense && b.density == GrassDensity::Sparse)
                            || (g.density == b.density && g.height > b.height)
                    }
                };
                if better {
                    best = Some(GrassCover {
                        density: g.density,
                        height: g.height,
                    });
                }
            }
        }
        best
    }

    /// The surface of the ground at `(x, y)` seen from above the grass but below bushes:
    /// the solid object standing there, else the grass, else bare ground.
    pub fn surface_at(&self, x: f64, y: f64) -> Surface {
        for o in &self.objects {
            if let Some((c, r)) = o.solid_footprint()
                && (x - c[0]).hypot(y - c[1]) <= r
            {
                return o.surface();
            }
        }
        match self.grass_at(x, y) {
            Some(g) if g.density == GrassDensity::Dense => Surface::DenseGrass,
            Some(_) => Surface::SparseGrass,
            None => Surface::Ground,
        }
    }

    /// The index of the first solid object whose footprint comes within `clearance` of the
    /// point `(x, y)`, and the gap (negative when overlapping).
    pub fn nearest_solid(&self, x: f64, y: f64) -> Option<(usize, f64)> {
        self.objects
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                o.solid_footprint()
                    .map(|(c, r)| (i, (x - c[0]).hypot(y - c[1]) - r))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The axis-aligned box `[xmin, ymin, xmax, ymax]` that holds the objects, the start and
    /// the goal, grown by `margin`.
    pub fn extent(&self, margin: f64) -> [f64; 4] {
        let mut b = [
            self.start.x.min(self.goal.x),
            self.start.y.min(self.goal.y),
            self.start.x.max(self.goal.x),
            self.start.y.max(self.goal.y),
        ];
        for o in &self.objects {
            let (c, r, _) = o.bounds();
            b[0] = b[0].min(c[0] - r);
            b[1] = b[1].min(c[1] - r);
            b[2] = b[2].max(c[0] + r);
            b[3] = b[3].max(c[1] + r);
        }
        [b[0] - margin, b[1] - margin, b[2] + margin, b[3] + margin]
    }
}
