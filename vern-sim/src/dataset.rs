//! Labelled tiles of the four vegetation classes, rendered from random viewpoints in random
//! worlds under random light: the training set of the classifier, in the folder-per-class
//! layout it reads (`root/sparse_grass/*.png`, `dense_grass`, `bush`, `tree`).
//!
//! Each tile is a quadrant of a camera image aimed at an object of the wanted class from 0.5
//! to 4 m away, with the camera's pitch, height and heading varied. A tile is kept when its
//! [true class](crate::TileTruth::class) is the wanted one and that class covers at least
//! [`DatasetConfig::min_purity`] of it (grass) or [`DatasetConfig::min_purity_non_pliable`]
//! (bush, tree): tiles are often partly occluded or mixed, as outdoors.
//!
//! # Examples
//! ```
//! use vern_core::VegetationClass;
//! use vern_sim::dataset::{DatasetConfig, DatasetGenerator};
//! let mut tiles = DatasetGenerator::new(DatasetConfig { tile_width: 32, ..DatasetConfig::default() })?;
//! let tile = tiles.tile(VegetationClass::Bush)?;
//! assert_eq!(tile.class, VegetationClass::Bush);
//! assert_eq!((tile.image.width(), tile.image.height()), (32, 24));
//! # Ok::<(), vern_sim::SimError>(())
//! ```

use std::path::Path;

use image::RgbImage;
use vern_core::{Pose2, TileGrid, VegetationClass};

use crate::camera::{Camera, CameraConfig, Light, TileTruth};
use crate::error::{Result, SimError};
use crate::family::Family;
use crate::rng::SimRng;
use crate::scenario::Scenario;
use crate::world::{Object, World};

/// Where the tiles' worlds come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WorldSource {
    /// The paper's four scenarios, in turn at random (default).
    #[default]
    Scenarios,
    /// Worlds of one [`Family`], so that a classifier can be trained on worlds of another
    /// kind than those it is evaluated on.
    Family(Family),
}

/// How the tiles are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DatasetConfig {
    /// Tile width, px; tiles are 4:3 like the camera's quadrants (default 96: 96 x 72).
    pub tile_width: u32,
    /// Seed of the worlds, viewpoints, light and noise (default 0).
    pub seed: u64,
    /// Smallest share of a grass tile its class must cover (default 0.45).
    pub min_purity: f64,
    /// Smallest share of a bush or tree tile its class must cover (default 0.45, as grass).
    /// Down to [`TileTruth::NON_PLIABLE_SHARE`] (0.2, the share at which the evaluation counts
    /// a tile as non-pliable), tiles partly showing a trunk or bush are learnt as such rather
    /// than left out: fewer trunks are called grass, more grass is called a bush or tree.
    pub min_purity_non_pliable: f64,
    /// Largest share of sky a tile may show (default 0.25).
    pub max_sky: f64,
    /// The share of views taken from the robot's own camera mount (height and pitch of
    /// [`CameraConfig::default`]) somewhere between a scenario's start and goal, facing
    /// roughly the goal, as the navigator sees the world; the rest are aimed at an object of
    /// the wanted class (default 0).
    pub robot_views: f64,
    /// The generator the worlds come from (default: [`WorldSource::Scenarios`]).
    pub source: WorldSource,
    /// The world seeds drawn from, `[lo, hi)`; `None` draws any 64-bit seed (default). A range
    /// of development seeds (below 10000) keeps the training worlds out of the reported ones.
    pub world_seeds: Option<(u64, u64)>,
    /// The season every world is seen in (default [`crate::Season::Summer`], the look of the
    /// committed weights' training).
    pub season: crate::Season,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            tile_width: 96,
            seed: 0,
            min_purity: 0.45,
            min_purity_non_pliable: 0.45,
            max_sky: 0.25,
            robot_views: 0.0,
            source: WorldSource::Scenarios,
            world_seeds: None,
            season: crate::Season::Summer,
        }
    }
}

impl DatasetConfig {
    /// The rule that labels its tiles: its purities and sky share.
    pub fn label_rule(&self) -> crate::LabelRule {
        crate::LabelRule {
            min_purity: self.min_purity,
            min_purity_non_pliable: self.min_purity_non_pliable,
            max_sky: self.max_sky,
        }
    }
}

/// One labelled tile.
#[derive(Clone, Debug, PartialEq)]
pub struct Tile {
    /// Its true class.
    pub class: VegetationClass,
    /// The pixels.
    pub image: RgbImage,
    /// What the tile shows, pixel by pixel.
    pub truth: TileTruth,
}

/// Renders labelled tiles on demand.
#[derive(Clone, Debug)]
pub struct DatasetGenerator {
    config: DatasetConfig,
    camera_base: CameraConfig,
    rng: SimRng,
    worlds: Vec<World>,
    /// Good tiles of other classes seen on the way, kept for later calls.
    pending: [Vec<Tile>; VegetationClass::COUNT],
    /// Views rendered, tiles kept.
    stats: (usize, usize),
}

/// The views tried for one tile before giving up.
const MAX_VIEWS: usize = 400;

impl DatasetGenerator {
    /// A generator with `config`.
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] for a tile narrower than 8 px or wider than 1024, shares
    /// outside `[0, 1]`, or an empty `world_seeds` range.
    pub fn new(config: DatasetConfig) -> Result<Self> {
        if !(8..=1024).contains(&config.tile_width) {
            return Err(SimError::from(vern_core::ConfigViolation::new(
                "tile_width",
                config.tile_width as f64,
                "must lie in [8, 1024]",
            )));
        }
        if let Some((lo, hi)) = config.world_seeds
            && lo >= hi
        {
            return Err(SimError::from(vern_core::ConfigViolation::new(
                "world_seeds",
                lo as f64,
                "must be a range lo..hi with lo < hi",
            )));
        }
        for (f, v) in [
            ("min_purity", config.min_purity),
            ("min_purity_non_pliable", config.min_purity_non_pliable),
            ("max_sky", config.max_sky),
            ("robot_views", config.robot_views),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(SimError::from(vern_core::ConfigViolation::new(
                    f,
                    v,
                    "must lie in [0, 1]",
                )));
            }
        }
        let w = 2 * config.tile_width;
        let h = (w * 3 / 4).max(2);
        Ok(Self {
            config,
            camera_base: CameraConfig::default().resized(w, h),
            rng: SimRng::stream(config.seed, 0xDA7A),
            worlds: Vec::new(),
            pending: Default::default(),
            stats: (0, 0),
        })
    }

    /// Views rendered and tiles kept so far.
    pub fn stats(&self) -> (usize, usize) {
        self.stats
    }

    /// The next world's seed, from `world_seeds` when it is set.
    fn world_seed(&mut self) -> u64 {
        match self.config.world_seeds {
            Some((lo, hi)) => lo + self.rng.next_u64() % (hi - lo),
            None => self.rng.next_u64(),
        }
    }

    /// A world that holds an object of `class`, and that object's index.
    /// `None` when a thousand draws found none (every scenario holds every class, so this
    /// does not happen with them; a family's world may lack one, and another is drawn).
    fn world_with(&mut self, class: VegetationClass) -> Option<(usize, usize)> {
        for _ in 0..1000 {
            // A fresh world one time in four, else one already made.
            if self.worlds.is_empty() || self.rng.chance(0.25) || self.worlds.len() < 4 {
                let mut w = match self.config.source {
                    WorldSource::Scenarios => {
                        let s = Scenario::ALL[self.rng.below(4)];
                        s.generate(self.world_seed())
                    }
                    WorldSource::Family(f) => f.generate(self.world_seed()),
                };
                w.look_seed = self.rng.next_u64();
                w.season = self.config.season;
                self.worlds.push(w);
                if self.worlds.len() > 64 {
                    self.worlds.remove(0);
                }
            }
            let wi = self.rng.below(self.worlds.len());
            let objs: Vec<usize> = self.worlds[wi]
                .objects
                .iter()
                .enumerate()
                .filter(|(_, o)| o.class() == Some(class))
                .map(|(i, _)| i)
                .collect();
            if !objs.is_empty() {
                return Some((wi, objs[self.rng.below(objs.len())]));
            }
        }
        None
    }

    /// The next tile of `class`.
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] only if no view among many shows the class well enough
    /// (a `min_purity` near 1 can do that), or no world holding the class turns up.
    pub fn tile(&mut self, class: VegetationClass) -> Result<Tile> {
        if let Some(tile) = self.pending[class.index()].pop() {
            self.stats.1 += 1;
            return Ok(tile);
        }
        for _ in 0..MAX_VIEWS {
            let Some((wi, oi)) = self.world_with(class) else {
                break;
            };
            let world = &self.worlds[wi];
            let (at, yaw, cam) = if self.rng.chance(self.config.robot_views) {
                // The robot's view: on the way from the start to the goal, facing it.
                let (s0, g) = ([world.start.x, world.start.y], [world.goal.x, world.goal.y]);
                let t = self.rng.next_f64();
                let (dx, dy) = (g[0] - s0[0], g[1] - s0[1]);
                let len = dx.hypot(dy).max(1e-9);
                let side = self.rng.uniform(-3.0, 3.0);
                let at = [
                    s0[0] + t * dx - side * dy / len,
                    s0[1] + t * dy + side * dx / len,
                ];
                if world
                    .nearest_solid(at[0], at[1])
                    .is_some_and(|(_, gap)| gap < 0.6)
                {
                    continue;
                }
                let yaw = dy.atan2(dx) + self.rng.uniform(-0.7, 0.7);
                let mut cam = self.camera_base;
                cam.pixel_noise = self.rng.uniform(1.0, 4.0);
                (at, yaw, cam)
            } else {
                let obj = &world.objects[oi];
                // Aim at the object from a random place around it.
                let (target, near, far) = match obj {
                    Object::Grass(g) => {
                        let (c, r) = g.shape.bounding_circle();
                        let mut p = c;
                        for _ in 0..20 {
                            let a = self.rng.uniform(0.0, core::f64::consts::TAU);
                            let q = [
                                c[0] + r * self.rng.next_f64().sqrt() * a.cos(),
                                c[1] + r * self.rng.next_f64().sqrt() * a.sin(),
                            ];
                            if g.shape.contains(q[0], q[1]) {
                                p = q;
                                break;
                            }
                        }
                        (p, 0.0, 3.0)
                    }
                    Object::Bush(b) => (b.at, b.radius + 0.4, b.radius + 2.0),
                    Object::Tree(t) => (t.at, t.trunk_radius + 0.6, t.trunk_radius + 3.0),
                    Object::Person(p) => (p.at, 1.0, 3.0),
                };
                // Pitch: down onto grass and bushes, level or up at trees.
                let (pitch_lo, pitch_hi) = match obj {
                    Object::Tree(_) => (-25.0, 20.0),
                    Object::Bush(_) => (10.0, 40.0),
                    _ => (0.0, 35.0),
                };
                let dist = self.rng.uniform(near, far);
                let a = self.rng.uniform(0.0, core::f64::consts::TAU);
                let at = [target[0] + dist * a.cos(), target[1] + dist * a.sin()];
                if world
                    .nearest_solid(at[0], at[1])
                    .is_some_and(|(_, gap)| gap < 0.5)
                {
                    continue;
                }
                let yaw =
                    (target[1] - at[1]).atan2(target[0] - at[0]) + self.rng.uniform(-0.35, 0.35);
                let mut cam = self.camera_base;
                cam.pitch = self.rng.uniform(pitch_lo, pitch_hi).to_radians();
                cam.position[2] = self.rng.uniform(0.45, 0.9);
                cam.pixel_noise = self.rng.uniform(1.0, 4.0);
                (at, yaw, cam)
            };
            let mut camera = Camera::new(cam)?;
            let light = Light::random(&mut self.rng);
            let mut noise = SimRng::new(self.rng.next_u64());
            let frame = camera.render(world, Pose2::new(at[0], at[1], yaw), &light, &mut noise);
            self.stats.0 += 1;
            let truths = frame.tile_truth(&TileGrid::QUADRANTS).map_err(|_| {
                SimError::from(vern_core::ConfigViolation::new(
                    "tile_width",
                    self.config.tile_width as f64,
                    "image smaller than its tiles",
                ))
            })?;
            let img = frame.to_image();
            let rule = self.config.label_rule();
            for (i, t) in truths.iter().enumerate() {
                let Some(c) = t.label(&rule) else { continue };
                if self.pending[c.index()].len() >= 4 {
                    continue;
                }
                let Ok(Some(r)) = TileGrid::QUADRANTS.tile_rect(i, frame.width, frame.height)
                else {
                    continue;
                };
                let image =
                    image::imageops::crop_imm(&img, r.u0, r.v0, r.width(), r.height()).to_image();
                self.pending[c.index()].push(Tile {
                    class: c,
                    image,
                    truth: *t,
                });
            }
            if let Some(tile) = self.pending[class.index()].pop() {
                self.stats.1 += 1;
                return Ok(tile);
            }
        }
        Err(SimError::from(vern_core::ConfigViolation::new(
            "min_purity",
            self.config.min_purity,
            "no view showed the class well enough",
        )))
    }

    /// Renders `per_class` tiles of each class and writes them as PNGs under `root`, in a
    /// folder per class (`root/bush/bush_0000.png`, ...). `progress` is called after each
    /// tile with the tiles done and the total.
    ///
    /// # Errors
    /// [`SimError::Io`] or [`SimError::Image`] when a folder or file cannot be written; as
    /// [`DatasetGenerator::tile`].
    pub fn write(
        &mut self,
        root: impl AsRef<Path>,
        per_class: usize,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<()> {
        let root = root.as_ref();
        let total = per_class * VegetationClass::COUNT;
        let mut done = 0;
        for class in VegetationClass::ALL {
            let dir = root.join(class.name());
            std::fs::create_dir_all(&dir).map_err(|source| SimError::Io {
                path: dir.clone(),
                source,
            })?;
            for k in 0..per_class {
                let tile = self.tile(class)?;
                let path = dir.join(format!("{}_{k:04}.png", class.name()));
                tile.image
                    .save(&path)
                    .map_err(|source| SimError::Image { path, source })?;
                done += 1;
                progress(done, total);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_come_from_the_family_and_the_seed_range_asked_for() {
        let mut g = DatasetGenerator::new(DatasetConfig {
            tile_width: 16,
            source: WorldSource::Family(Family::Occluded),
            world_seeds: Some((100, 110)),
            ..DatasetConfig::default()
        })
        .unwrap();
        for class in VegetationClass::ALL {
            assert_eq!(g.tile(class).unwrap().class, class);
        }
        assert!(!g.worlds.is_empty());
        for w in &g.worlds {
            let seed: u64 = w
                .name
                .strip_prefix("occluded-seed-")
                .unwrap()
                .parse()
                .unwrap();
            assert!((100..110).contains(&seed), "{}", w.name);
        }
        let empty = DatasetConfig {
            world_seeds: Some((5, 5)),
            ..DatasetConfig::default()
        };
        assert!(DatasetGenerator::new(empty).is_err());
    }
}
