//! A pinhole RGB camera that renders the world with a procedural look per kind, and the true
//! class of every pixel and tile.

use std::path::Path;

use vern_core::{Pose2, RgbImageView, TileGrid, VegetationClass};

use crate::error::{Result, SimError, non_negative, positive};
use crate::grass::{BladeHit, Sway, nearest_blade, object_seed};
use crate::rng::{SimRng, mix, unit};
use crate::scene::{AngularIndex, Layer, Part, SolidHit, hit_solid};
use crate::texture::*;
use crate::world::{GrassDensity, Object, Surface, World, WorldFrame};

/// The camera's configuration. The default matches vern-costmap's default camera: 640 x 480,
/// fx = fy = 320 (90 degrees across), on the front of a Spot's back (0.4 m ahead of the
/// body's centre, 0.85 m up: the body stands 840 mm high in the Spot SDK's specifications),
/// pitched 20 degrees down so that every tile of the default 2 x 2 grid sees ground.
/// [`CameraConfig::position`], [`CameraConfig::yaw`] and [`CameraConfig::pitch`] mount it
/// anywhere on the body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraConfig {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along u, px.
    pub fx: f64,
    /// Focal length along v, px.
    pub fy: f64,
    /// Principal point, px.
    pub cx: f64,
    /// Principal point, px.
    pub cy: f64,
    /// Position in the robot frame, m.
    pub position: [f64; 3],
    /// Heading of the optical axis in the robot frame, rad.
    pub yaw: f64,
    /// Downward pitch of the optical axis, rad.
    pub pitch: f64,
    /// Distance of the haze: colours fade to the horizon's as `1 - exp(-t / haze)`, m.
    pub haze: f64,
    /// Standard deviation of the pixel noise, in 8-bit levels (default 2).
    pub pixel_noise: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 320.0,
            fy: 320.0,
            cx: 320.0,
            cy: 240.0,
            position: [0.4, 0.0, 0.85],
            yaw: 0.0,
            pitch: 20f64.to_radians(),
            haze: 80.0,
            pixel_noise: 2.0,
        }
    }
}

impl CameraConfig {
    /// The same camera at another resolution: the field of view is kept (intrinsics scale
    /// with the width and height).
    ///
    /// # Examples
    /// ```
    /// let c = vern_sim::CameraConfig::default().resized(160, 120);
    /// assert_eq!((c.fx, c.cy), (80.0, 60.0));
    /// ```
    pub fn resized(self, width: u32, height: u32) -> Self {
        let (kx, ky) = (
            width as f64 / self.width as f64,
            height as f64 / self.height as f64,
        );
        Self {
            width,
            height,
            fx: self.fx * kx,
            fy: self.fy * ky,
            cx: self.cx * kx,
            cy: self.cy * ky,
            ..self
        }
    }

    /// The most pixels a rendered image may have: each is one ray cast per frame.
    pub const MAX_PIXELS: u64 = 1 << 24;

    /// Checks the configuration.
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] for an empty image or one of more than
    /// [`CameraConfig::MAX_PIXELS`], focal lengths that are not positive, a position at or
    /// below the ground, or non-finite angles.
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(SimError::from(vern_core::ConfigViolation::new(
                "width/height",
                0.0,
                "image must have at least one pixel",
            )));
        }
        let pixels = (self.width as u64) * (self.height as u64);
        if pixels > Self::MAX_PIXELS {
            return Err(SimError::from(vern_core::ConfigViolation::new(
                "width/height",
                pixels as f64,
                "image must have at most 2^24 pixels (4096 x 4096)",
            )));
        }
        positive("fx", self.fx)?;
        positive("fy", self.fy)?;
        positive("haze", self.haze)?;
        non_negative("pixel_noise", self.pixel_noise)?;
        positive("position z", self.position[2])?;
        for (f, v) in [
            ("cx", self.cx),
            ("cy", self.cy),
            ("yaw", self.yaw),
            ("pitch", self.pitch),
            ("position x", self.position[0]),
            ("position y", self.position[1]),
        ] {
            vern_core::require_finite(f, v)?;
        }
        Ok(())
    }
}

/// The light of a frame: the sun's direction, its strength and colour, and the ambient share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Overall brightness (1 is a clear noon).
    pub intensity: f64,
    /// Colour of the light, per channel.
    pub tint: [f64; 3],
    /// Sun azimuth, world frame, rad.
    pub sun_azimuth: f64,
    /// Sun elevation, rad.
    pub sun_elevation: f64,
    /// Share of light that is ambient (overcast is near 1).
    pub ambient: f64,
}

impl Default for Light {
    fn default() -> Self {
        Self {
            intensity: 1.0,
            tint: [1.0, 1.0, 1.0],
            sun_azimuth: 0.8,
            sun_elevation: 0.9,
            ambient: 0.45,
        }
    }
}

impl Light {
    /// A random outdoor light: from dim overcast to bright sun, warm to cool, any sun
    /// direction.
    pub fn random(rng: &mut SimRng) -> Self {
        let warm = rng.uniform(-1.0, 1.0);
        Self {
            intensity: rng.uniform(0.55, 1.35),
            tint: [1.0 + 0.12 * warm, 1.0, 1.0 - 0.15 * warm],
            sun_azimuth: rng.uniform(-core::f64::consts::PI, core::f64::consts::PI),
            sun_elevation: rng.uniform(0.25, 1.3),
            ambient: rng.uniform(0.3, 0.85),
        }
    }

    fn sun(&self) -> [f64; 3] {
        let (se, ce) = self.sun_elevation.sin_cos();
        let (sa, ca) = self.sun_azimuth.sin_cos();
        [ce * ca, ce * sa, se]
    }
}

/// One rendered image: packed RGB8, row 0 at the top, and each pixel's true surface.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraFrame {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Packed RGB8 pixels.
    pub rgb: Vec<u8>,
    /// The true surface under each pixel (row-major).
    pub surfaces: Vec<Surface>,
    /// The index in [`World::objects`] of the bush, tree or person under each pixel
    /// (row-major), [`CameraFrame::NO_SOLID`] where the pixel shows none; empty for a frame
    /// built by hand, whose tiles then name no solid.
    pub solids: Vec<u32>,
}

impl CameraFrame {
    /// The entry of [`CameraFrame::solids`] for a pixel that shows no bush, tree or person.
    pub const NO_SOLID: u32 = u32::MAX;

    /// The image as the view that vern-core's classifier seam takes.
    ///
    /// # Errors
    /// [`vern_core::Error::ImageSize`] only for a frame built by hand with wrong sizes.
    pub fn view(&self) -> vern_core::Result<RgbImageView<'_>> {
        RgbImageView::new(self.width, self.height, &self.rgb)
    }

    /// The image as an `image` crate buffer (black, for a frame built by hand whose pixels
    /// do not match its size).
    pub fn to_image(&self) -> image::RgbImage {
        image::RgbImage::from_raw(self.width, self.height, self.rgb.clone())
            .unwrap_or_else(|| image::RgbImage::new(self.width, self.height))
    }

    /// Writes the image as a PNG.
    ///
    /// # Errors
    /// [`SimError::Image`] when it cannot be written.
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        self.to_image()
            .save(path)
            .map_err(|source| SimError::Image {
                path: path.to_owned(),
                source,
            })
    }

    /// The true content of each tile of `grid`, in the grid's order.
    ///
    /// # Errors
    /// [`vern_core::Error::ImageTooSmall`] when the image has fewer pixels than tiles;
    /// [`vern_core::Error::ImageSize`] for a frame built by hand whose surfaces do not match
    /// its size.
    pub fn tile_truth(&self, grid: &TileGrid) -> vern_core::Result<Vec<TileTruth>> {
        let n = self.width as usize * self.height as usize;
        if self.surfaces.len() != n {
            return Err(vern_core::Error::ImageSize {
                width: self.width,
                height: self.height,
                expected: n,
                got: self.surfaces.len(),
            });
        }
        let solids = (self.solids.len() == n).then_some(self.solids.as_slice());
        let mut out = Vec::with_capacity(grid.len());
        // Pixels per solid in one tile; a tile shows a handful of objects at most.
        let mut per_solid: Vec<(u32, u32)> = Vec::new();
        for i in 0..grid.len() {
            let Some(r) = grid.tile_rect(i, self.width, self.height)? else {
                continue;
            };
            let mut t = TileTruth::default();
            per_solid.clear();
            for v in r.v0..r.v1 {
                for u in r.u0..r.u1 {
                    let k = (v * self.width + u) as usize;
                    let s = self.surfaces[k];
                    t.counts[s.index()] += 1;
                    t.total += 1;
                    if let Some(&o) = solids.and_then(|ids| ids.get(k))
                        && o != Self::NO_SOLID
                    {
                        match per_solid.iter_mut().find(|(id, _)| *id == o) {
                            Some((_, c)) => *c += 1,
                            None => per_solid.push((o, 1)),
                        }
                    }
                }
            }
            t.solid = per_solid
                .iter()
                .max_by_key(|&&(id, c)| (c, core::cmp::Reverse(id)))
                .map(|&(id, _)| id as usize);
            out.push(t);
        }
        Ok(out)
    }
}

/// The true content of a tile: how many of its pixels show each [`Surface`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TileTruth {
    /// Pixels per surface, indexed by [`Surface::index`].
    pub counts: [u32; Surface::COUNT],
    /// All pixels of the tile.
    pub total: u32,
    /// The bush, tree or person that fills most of the tile's pixels (its index in
    /// [`World::objects`]); `None` when the tile shows none.
    pub solid: Option<usize>,
}

impl TileTruth {
    /// The share of a tile that must show bushes, trees or people for the tile to count as
    /// non-pliable (one fifth).
    pub const NON_PLIABLE_SHARE: f64 = 0.2;

    /// The share of the tile's pixels that show `s`.
    pub fn fraction(&self, s: Surface) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.counts[s.index()] as f64 / self.total as f64
        }
    }

    /// The share that shows bushes, trees or people.
    pub fn non_pliable_fraction(&self) -> f64 {
        self.fraction(Surface::Bush) + self.fraction(Surface::Tree) + self.fraction(Surface::Person)
    }

    /// `true` when at least [`TileTruth::NON_PLIABLE_SHARE`] of the tile shows bushes, trees or
    /// people: a tile whose footprint the robot must not be told is grass (the denominator of
    /// the false positive rate).
    pub fn is_non_pliable(&self) -> bool {
        self.non_pliable_fraction() >= Self::NON_PLIABLE_SHARE
    }

    /// The tile's true vegetation class: for a non-pliable tile, bush or tree (whichever shows
    /// more; `None` when a person shows more than both); otherwise the grass that shows more
    /// (`None` for a tile of bare ground or sky only).
    pub fn class(&self) -> Option<VegetationClass> {
        let c = |s: Surface| self.counts[s.index()];
        if self.is_non_pliable() {
            let (b, t, p) = (c(Surface::Bush), c(Surface::Tree), c(Surface::Person));
            if p > b && p > t {
                None
            } else if t >= b {
                Some(VegetationClass::Tree)
            } else {
                Some(VegetationClass::Bush)
            }
        } else {
            let (s, d) = (c(Surface::SparseGrass), c(Surface::DenseGrass));
            if s == 0 && d == 0 {
                None
            } else if d >= s {
                Some(VegetationClass::DenseGrass)
            } else {
                Some(VegetationClass::SparseGrass)
            }
        }
    }

    /// The tile's class when `rule` gives it one: its [`TileTruth::class`] covering at least
    /// the rule's purity for that class, with no more sky than the rule allows.
    ///
    /// # Examples
    /// ```
    /// use vern_sim::{LabelRule, Surface, TileTruth};
    /// let mut t = TileTruth { counts: [0; Surface::COUNT], total: 100, solid: None };
    /// t.counts[Surface::DenseGrass.index()] = 40;
    /// t.counts[Surface::SparseGrass.index()] = 10;
    /// t.counts[Surface::Ground.index()] = 50;
    /// // Dense grass shows most, but on 40 % of the tile: mixed, no label.
    /// assert_eq!(t.label(&LabelRule::default()), None);
    /// t.counts[Surface::DenseGrass.index()] = 50;
    /// t.counts[Surface::Ground.index()] = 40;
    /// assert_eq!(t.label(&LabelRule::default()), Some(vern_core::VegetationClass::DenseGrass));
    /// ```
    pub fn label(&self, rule: &LabelRule) -> Option<VegetationClass> {
        let c = self.class()?;
        let min = if c.is_pliable() {
            rule.min_purity
        } else {
            rule.min_purity_non_pliable
        };
        (self.purity() >= min && self.fraction(Surface::Sky) <= rule.max_sky).then_some(c)
    }

    /// The share of the tile that shows its [`TileTruth::class`].
    pub fn purity(&self) -> f64 {
        match self.class() {
            Some(VegetationClass::SparseGrass) => self.fraction(Surface::SparseGrass),
            Some(VegetationClass::DenseGrass) => self.fraction(Surface::DenseGrass),
            Some(VegetationClass::Bush) => self.fraction(Surface::Bush),
            Some(VegetationClass::Tree) => self.fraction(Surface::Tree),
            None => 0.0,
        }
    }
}

/// Which tiles carry a label for training and scoring a classifier, the one rule the dataset
/// generator and the closed-loop evaluation share: a tile's [`TileTruth::class`], when that
/// class covers enough of it and little of it is sky.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelRule {
    /// Smallest share of a grass tile its class must cover (default 0.45).
    pub min_purity: f64,
    /// Smallest share of a bush or tree tile its class must cover (default 0.45, as grass).
    pub min_purity_non_pliable: f64,
    /// Largest share of sky a tile may show (default 0.25).
    pub max_sky: f64,
}

impl Default for LabelRule {
    fn default() -> Self {
        Self {
            min_purity: 0.45,
            min_purity_non_pliable: 0.45,
            max_sky: 0.25,
        }
    }
}

/// What a pixel's ray met.
enum Seen {
    Sky,
    Ground(f64),
    Solid(SolidHit),
    Blade {
        t: f64,
        object: usize,
        /// Height on the blade as a share of the blade's height.
        z_frac: f64,
        hash: u64,
    },
}

/// A simulated camera. It keeps its working memory between frames.
#[derive(Clone, Debug)]
pub struct Camera {
    config: CameraConfig,
    /// Unit rays of each pixel in the robot frame.
    rays: Vec<[f64; 3]>,
    /// Bearing of each pixel's ray in the robot frame, rad.
    bearings: Vec<f64>,
    index: AngularIndex,
    canopies: AngularIndex,
    scratch: Vec<f64>,
    intervals: Vec<(f64, f64)>,
    owners: Vec<u32>,
    covered: Vec<(f64, f64)>,
}

impl Camera {
    /// A camera with `config`.
    ///
    /// # Errors
    /// As [`CameraConfig::validate`].
    pub fn new(config: CameraConfig) -> Result<Self> {
        config.validate()?;
        let (sp, cp) = config.pitch.sin_cos();
        let (sy, cy) = config.yaw.sin_cos();
        // Optical axes in the robot frame before the yaw: forward F, right R, down D.
        let f = [cp, 0.0, -sp];
        let r = [0.0, -1.0, 0.0];
        let dn = [-sp, 0.0, -cp];
        // At most MAX_PIXELS, as validated.
        let mut rays = Vec::with_capacity(config.width as usize * config.height as usize);
        for v in 0..config.height {
            for u in 0..config.width {
                let x = (u as f64 + 0.5 - config.cx) / config.fx;
                let y = (v as f64 + 0.5 - config.cy) / config.fy;
                let d = [
                    f[0] + x * r[0] + y * dn[0],
                    f[1] + x * r[1] + y * dn[1],
                    f[2] + x * r[2] + y * dn[2],
                ];
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let d = [d[0] / n, d[1] / n, d[2] / n];
                rays.push([cy * d[0] - sy * d[1], sy * d[0] + cy * d[1], d[2]]);
            }
        }
        let bearings = rays.iter().map(|r| r[1].atan2(r[0])).collect();
        Ok(Self {
            config,
            rays,
            bearings,
            index: AngularIndex::default(),
            canopies: AngularIndex::default(),
            scratch: Vec::new(),
            intervals: Vec::new(),
            owners: Vec::new(),
            covered: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// Renders the view of a robot at `pose` in `world` under `light`. The grass's blades stand
    /// where the world's seed put them, the same blades the lidar meets; the wind's lean of
    /// their tips and the pixel noise are drawn from `rng`, so the same seed gives the same
    /// image.
    pub fn render_into(
        &mut self,
        world: &World,
        pose: Pose2<WorldFrame>,
        light: &Light,
        rng: &mut SimRng,
        out: &mut CameraFrame,
    ) {
        let c = self.config;
        let (sy, cy) = pose.yaw.sin_cos();
        let o = [
            pose.x + cy * c.position[0] - sy * c.position[1],
            pose.y + sy * c.position[0] + cy * c.position[1],
            c.position[2],
        ];
        self.index
            .build(world, o[0], o[1], 4.0 * c.haze, 720, Layer::Low);
        self.canopies
            .build(world, o[0], o[1], 4.0 * c.haze, 360, Layer::Canopy);
        out.width = c.width;
        out.height = c.height;
        out.rgb.clear();
        out.surfaces.clear();
        out.solids.clear();
        out.rgb.reserve(self.rays.len() * 3);
        out.surfaces.reserve(self.rays.len());
        out.solids.reserve(self.rays.len());
        let sun = light.sun();
        let sway = Sway::draw(world.sway, rng);
        for i in 0..self.rays.len() {
            let dl = self.rays[i];
            let d = [cy * dl[0] - sy * dl[1], sy * dl[0] + cy * dl[1], dl[2]];
            let seen = self.trace(world, o, d, pose.yaw + self.bearings[i], &sway);
            let (col, surface) = shade(world, &seen, o, d, light, sun, &self.index);
            let t = match seen {
                Seen::Sky => f64::INFINITY,
                Seen::Ground(t) | Seen::Blade { t, .. } => t,
                Seen::Solid(h) => h.t,
            };
            let col = if t.is_finite() {
                let fog = 1.0 - (-t / c.haze).exp();
                lerp3(col, sky_color(0.0, light), fog)
            } else {
                col
            };
            for ch in col {
                let v = ch * 255.0 + c.pixel_noise * rng.normal();
                out.rgb.push(v.clamp(0.0, 255.0) as u8);
            }
            out.surfaces.push(surface);
            out.solids.push(match seen {
                Seen::Solid(h) => h.object as u32,
                _ => CameraFrame::NO_SOLID,
            });
        }
    }

    /// As [`Camera::render_into`], into a new frame.
    pub fn render(
        &mut self,
        world: &World,
        pose: Pose2<WorldFrame>,
        light: &Light,
        rng: &mut SimRng,
    ) -> CameraFrame {
        let mut out = CameraFrame::default();
        self.render_into(world, pose, light, rng, &mut out);
        out
    }

    fn trace(
        &mut self,
        world: &World,
        o: [f64; 3],
        d: [f64; 3],
        bearing: f64,
        sway: &Sway,
    ) -> Seen {
        let mut seen = if d[2] < -1e-12 {
            Seen::Ground(-o[2] / d[2])
        } else {
            Seen::Sky
        };
        let mut best = match seen {
            Seen::Ground(t) => t,
            _ => f64::INFINITY,
        };
        let cands = self.index.candidates(bearing);
        for &k in cands {
            if let Some(h) = hit_solid(k as usize, &world.objects[k as usize], o, d, Layer::Low)
                && h.t < best
            {
                best = h.t;
                seen = Seen::Solid(h);
            }
        }
        if d[2] > 0.0 || o[2] >= self.canopies.lowest {
            for &k in self.canopies.candidates(bearing) {
                let obj = &world.objects[k as usize];
                if let Some(h) = hit_solid(k as usize, obj, o, d, Layer::Canopy)
                    && h.t < best
                {
                    best = h.t;
                    seen = Seen::Solid(h);
                }
            }
        }
        // Every patch's stretches of the ray's ground track first: where patches overlap,
        // only the covering one's tufts stand.
        self.intervals.clear();
        self.owners.clear();
        for &k in cands {
            if let Object::Grass(g) = &world.objects[k as usize] {
                let before = self.intervals.len();
                g.shape.line_intervals(
                    [o[0], o[1]],
                    [d[0], d[1]],
                    &mut self.scratch,
                    &mut self.intervals,
                );
                self.owners
                    .extend(core::iter::repeat_n(k, self.intervals.len() - before));
            }
        }
        // The intervals are parameters of the ray itself (its ground track was traced with the
        // ray's own horizontal part), so they need no scaling.
        if let Some((BladeHit { t, z_frac, hash }, k)) = nearest_blade(
            world,
            &self.intervals,
            &self.owners,
            1.0,
            o,
            d,
            best,
            sway,
            &mut self.covered,
        ) {
            seen = Seen::Blade {
                t,
                object: k as usize,
                z_frac,
                hash,
            };
        }
        seen
    }
}

fn sky_color(elevation: f64, light: &Light) -> Rgb {
    let horizon = [0.74, 0.78, 0.82];
    let zenith = [0.36, 0.52, 0.80];
    let overcast = (light.ambient - 0.3) / 0.55;
    let clear = lerp3(horizon, zenith, elevation.clamp(0.0, 1.0).sqrt());
    let c = lerp3(clear, [0.72, 0.73, 0.75], overcast.clamp(0.0, 1.0));
    apply_light(c, light, 1.0)
}

fn apply_light(c: Rgb, light: &Light, diffuse: f64) -> Rgb {
    let k = light.intensity * (light.ambient + (1.0 - light.ambient) * diffuse.clamp(0.0, 1.0));
    [
        c[0] * k * light.tint[0],
        c[1] * k * light.tint[1],
        c[2] * k * light.tint[2],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn ground_surface(world: &World, x: f64, y: f64, index: &AngularIndex, o: [f64; 3]) -> Surface {
    let mut s = Surface::Ground;
    for &k in index.candidates((y - o[1]).atan2(x - o[0])) {
        if let Object::Grass(g) = &world.objects[k as usize]
            && g.shape.contains(x, y)
        {
            s = match g.density {
                GrassDensity::Dense => return Surface::DenseGrass,
                GrassDensity::Sparse => Surface::SparseGrass,
            };
        }
    }
    s
}

fn shade(
    world: &World,
    seen: &Seen,
    o: [f64; 3],
    d: [f64; 3],
    light: &Light,
    sun: [f64; 3],
    index: &AngularIndex,
) -> (Rgb, Surface) {
    let seed = world.look_seed;
    let look = match world.season {
        crate::Season::Summer => &SUMMER,
        crate::Season::Autumn => &AUTUMN,
    };
    match *seen {
        Seen::Sky => (sky_color(d[2].max(0.0), light), Surface::Sky),
        Seen::Ground(t) => {
            let (x, y) = (o[0] + t * d[0], o[1] + t * d[1]);
            let surface = ground_surface(world, x, y, index, o);
            let n = fbm2(x * 1.7, y * 1.7, seed ^ 0xA1);
            let fine = noise2(x * 14.0, y * 14.0, seed ^ 0xA2);
            let mut c = lerp3(SOIL, look.litter, n);
            if surface != Surface::Ground {
                // Short green under the blades.
                c = lerp3(c, [0.26, 0.34, 0.15], 0.5);
            }
            c = scale3(c, 0.8 + 0.4 * fine);
            (apply_light(c, light, sun[2]), surface)
        }
        Seen::Blade {
            object,
            z_frac,
            hash,
            ..
        } => {
            let Object::Grass(g) = &world.objects[object] else {
                return ([0.0; 3], Surface::Ground);
            };
            let oseed = object_seed(world, object);
            let dry =
                unit(mix(oseed ^ 0xD)) * 0.9 + 0.2 * (unit(mix(hash ^ 21)) - 0.5) + look.dryness;
            let green = from_palette(look.grass_green, mix(oseed ^ hash.rotate_left(7)));
            let straw = from_palette(look.grass_dry, mix(hash ^ 22));
            let mut c = lerp3(green, straw, dry.clamp(0.0, 1.0));
            c = jitter(c, mix(hash ^ 23), 0.18);
            let ao = match g.density {
                GrassDensity::Dense => 0.3 + 0.7 * z_frac.powf(0.8),
                GrassDensity::Sparse => 0.6 + 0.4 * z_frac,
            };
            c = scale3(c, ao * (0.9 + 0.25 * z_frac));
            let facing = 0.3 + 0.7 * unit(mix(hash ^ 24));
            let diffuse = facing * (0.4 + 0.6 * sun[2].max(0.0));
            (
                apply_light(c, light, diffuse),
                world.objects[object].surface(),
            )
        }
        Seen::Solid(h) => {
            let obj = &world.objects[h.object];
            let oseed = object_seed(world, h.object);
            let p = [o[0] + h.t * d[0], o[1] + h.t * d[1], o[2] + h.t * d[2]];
            let diffuse = dot(h.normal, sun).max(0.0);
            let c = match (h.part, obj) {
                (Part::Bush, _) => foliage(p, 0.05, look.bush, oseed),
                (Part::Canopy, _) => foliage(p, 0.09, look.canopy, oseed),
                (Part::Trunk, Object::Tree(t)) => {
                    let ang = (p[1] - t.at[1]).atan2(p[0] - t.at[0]);
                    let s = ang * t.trunk_radius;
                    let base = from_palette(&BARK, oseed);
                    let ridge = fbm2(s * 22.0, p[2] * 2.2, oseed ^ 0xB1);
                    let crack =
                        ((s * 9.0 + 0.6 * noise2(p[2] * 3.0, s, oseed)).fract() - 0.5).abs();
                    let k = 0.55 + 0.5 * ridge - if crack < 0.1 { 0.3 } else { 0.0 };
                    let moss = noise2(s * 4.0, p[2] * 1.5, oseed ^ 0xB2);
                    let c = if moss > 0.72 {
                        lerp3(base, [0.28, 0.36, 0.16], 0.6)
                    } else {
                        base
                    };
                    scale3(c, k)
                }
                (Part::Person, Object::Person(pe)) => {
                    let zf = p[2] / pe.height;
                    let ang = (p[1] - pe.at[1]).atan2(p[0] - pe.at[0]);
                    let fold =
                        0.85 + 0.15 * (ang * 9.0 + 4.0 * noise2(p[2] * 3.0, ang, oseed)).sin();
                    let c = if zf > 0.87 {
                        from_palette(
                            &[[0.62, 0.45, 0.35], [0.35, 0.24, 0.18], [0.15, 0.12, 0.1]],
                            oseed,
                        )
                    } else if zf > 0.5 {
                        from_palette(&CLOTHING, mix(oseed ^ 1))
                    } else {
                        from_palette(&CLOTHING, mix(oseed ^ 2))
                    };
                    scale3(c, fold)
                }
                _ => [0.3, 0.3, 0.3],
            };
            (apply_light(c, light, diffuse), obj.surface())
        }
    }
}

/// Leaves: cellular noise of `cell` metres, each leaf its own shade of the palette, dark
/// between leaves.
fn foliage(p: [f64; 3], cell: f64, palette: &[Rgb], seed: u64) -> Rgb {
    let base = from_palette(palette, seed);
    let (f1, leaf) = cellular3(p, cell, seed);
    let c = jitter(base, leaf, 0.35);
    let edge = if f1 > 0.62 { 0.45 } else { 1.0 - 0.5 * f1 };
    scale3(c, edge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizon_row_matches_the_costmap_camera() {
        // vern-costmap's default camera puts the horizon at row 124 of 480.
        let cam = Camera::new(CameraConfig::default()).unwrap();
        let w = 640usize;
        let up = |v: usize| cam.rays[v * w + 320][2];
        assert!(up(123) > 0.0 && up(124) < 0.0, "{} {}", up(123), up(124));
    }
}
