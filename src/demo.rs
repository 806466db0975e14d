//! A small, deterministic vegetation scene and a VLP-16-like lidar, for the examples, benches
//! and tests that need a realistic cloud without the full simulator.
//!
//! Objects stand on flat ground (z = 0): tree trunks and bushes are solid vertical cylinders;
//! grass is a cylinder of tall blades that returns a ray at a random depth, more often the
//! denser the grass. Rays are cast from the lidar in the robot frame; a ray that meets nothing
//! within range returns a NaN point, as an organised `PointCloud2` from a spinning lidar does,
//! so the cloud always holds `rings x azimuths` points.

use vern_core::VegetationClass;

/// The obstacle points of PythonRobotics' DWA scenario (odom, m): start `(0, 0)` facing
/// `pi/8`, goal `(10, 10)`, robot radius 1 m.
pub const PYTHONROBOTICS_OBSTACLES: [(f64, f64); 15] = [
    (-1.0, -1.0),
    (0.0, 2.0),
    (4.0, 2.0),
    (5.0, 4.0),
    (5.0, 5.0),
    (5.0, 6.0),
    (5.0, 9.0),
    (8.0, 9.0),
    (7.0, 9.0),
    (8.0, 10.0),
    (9.0, 11.0),
    (12.0, 13.0),
    (12.0, 12.0),
    (15.0, 15.0),
    (13.0, 13.0),
];

/// A SplitMix64 generator: tiny, seedable, reproducible across platforms.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform sample in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One object of a demo scene, in the robot frame (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneObject {
    /// The object's true class.
    pub class: VegetationClass,
    /// Centre on the ground, m.
    pub at: [f64; 2],
    /// Radius, m (a trunk's radius for a tree).
    pub radius: f64,
    /// Height, m.
    pub height: f64,
    /// For grass: the chance per metre that a ray inside it returns (ignored for solids).
    pub density: f64,
}

impl SceneObject {
    /// A tree trunk of `radius` and `height`.
    pub fn tree(at: [f64; 2], radius: f64, height: f64) -> Self {
        Self {
            class: VegetationClass::Tree,
            at,
            radius,
            height,
            density: 0.0,
        }
    }

    /// A bush of `radius` and `height`.
    pub fn bush(at: [f64; 2], radius: f64, height: f64) -> Self {
        Self {
            class: VegetationClass::Bush,
            at,
            radius,
            height,
            density: 0.0,
        }
    }

    /// A disc of dense (`dense = true`) or sparse grass of `radius` and `height`.
    pub fn grass(at: [f64; 2], radius: f64, height: f64, dense: bool) -> Self {
        Self {
            class: if dense {
                VegetationClass::DenseGrass
            } else {
                VegetationClass::SparseGrass
            },
            at,
            radius,
            height,
            density: if dense { 4.0 } else { 1.2 },
        }
    }

    /// The ray parameters `(t_in, t_out)` at which a ray from `o` along `d` is inside the
    /// object's cylinder (side, top and ground), or `None`.
    fn span(&self, o: [f64; 3], d: [f64; 3]) -> Option<(f64, f64)> {
        let (px, py) = (o[0] - self.at[0], o[1] - self.at[1]);
        let a = d[0] * d[0] + d[1] * d[1];
        let (mut t0, mut t1) = if a < 1e-12 {
            if px * px + py * py > self.radius * self.radius {
                return None;
            }
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let b = px * d[0] + py * d[1];
            let c = px * px + py * py - self.radius * self.radius;
            let disc = b * b - a * c;
            if disc < 0.0 {
                return None;
            }
            let s = disc.sqrt();
            ((-b - s) / a, (-b + s) / a)
        };
        // Clip to 0 <= z <= height.
        if d[2].abs() < 1e-12 {
            if o[2] < 0.0 || o[2] > self.height {
                return None;
            }
        } else {
            let (za, zb) = ((0.0 - o[2]) / d[2], (self.height - o[2]) / d[2]);
            t0 = t0.max(za.min(zb));
            t1 = t1.min(za.max(zb));
        }
        t0 = t0.max(0.0);
        (t0 < t1).then_some((t0, t1))
    }
}

/// A VLP-16-like spinning lidar: rings evenly spread over a vertical field, azimuths evenly
/// over 360 degrees, mounted at `height` in the robot frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DemoLidar {
    /// Rings (default: `16`).
    pub rings: usize,
    /// Azimuth steps a revolution (default: `1800`, 0.2 degrees).
    pub azimuths: usize,
    /// Half the vertical field of view, rad (default: 15 degrees).
    pub half_fov: f64,
    /// Mount height, m (default: `0.6`).
    pub height: f64,
    /// Largest range, m (default: `30.0`).
    pub max_range: f64,
}

impl Default for DemoLidar {
    fn default() -> Self {
        Self {
            rings: 16,
            azimuths: 1800,
            half_fov: 15f64.to_radians(),
            height: 0.6,
            max_range: 30.0,
        }
    }
}

/// A scene of objects around a robot at the origin.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DemoScene {
    /// The objects, robot frame.
    pub objects: Vec<SceneObject>,
}

impl DemoScene {
    /// The scene of the `costmap_scene` example: dense grass ahead on the left (seen by Q1), a
    /// tree ahead on the right (Q2), a bush near on the left (Q3), sparse grass near on the right
    /// (Q4), and a bush behind the robot that no tile sees.
    pub fn example() -> Self {
        Self {
            objects: vec![
                SceneObject::grass([3.4, 1.0], 1.1, 1.0, true),
                SceneObject::tree([4.2, -1.2], 0.3, 6.0),
                SceneObject::bush([1.4, 0.9], 0.35, 0.4),
                SceneObject::grass([1.4, -0.9], 0.5, 0.6, false),
                SceneObject::bush([-2.5, 1.0], 0.5, 0.45),
            ],
        }
    }

    /// One revolution of `lidar`: `rings x azimuths` points `[x, y, z]` in the robot frame,
    /// ring-major; NaN where a ray meets nothing within range. Grass returns are drawn from
    /// `rng`.
    pub fn scan(&self, lidar: &DemoLidar, rng: &mut SplitMix64) -> Vec<[f32; 3]> {
        let mut out = Vec::with_capacity(lidar.rings * lidar.azimuths);
        let o = [0.0, 0.0, lidar.height];
        for ring in 0..lidar.rings {
            let elev = if lidar.rings > 1 {
                -lidar.half_fov + 2.0 * lidar.half_fov * ring as f64 / (lidar.rings - 1) as f64
            } else {
                0.0
            };
            let (se, ce) = elev.sin_cos();
            for k in 0..lidar.azimuths {
                let az = k as f64 * core::f64::consts::TAU / lidar.azimuths as f64;
                let (sa, ca) = az.sin_cos();
                let d = [ce * ca, ce * sa, se];
                let t = self.cast(o, d, lidar.max_range, rng);
                out.push(match t {
                    Some(t) => [
                        (o[0] + t * d[0]) as f32,
                        (o[1] + t * d[1]) as f32,
                        (o[2] + t * d[2]) as f32,
                    ],
                    None => [f32::NAN; 3],
                });
            }
        }
        out
    }

    /// The range at which the ray from `o` along unit `d` returns, if it does.
    fn cast(&self, o: [f64; 3], d: [f64; 3], max_range: f64, rng: &mut SplitMix64) -> Option<f64> {
        // The nearest solid surface, or the ground.
        let mut hit = if d[2] < 0.0 {
            -o[2] / d[2]
        } else {
            f64::INFINITY
        };
        for obj in self.objects.iter().filter(|o| !o.class.is_pliable()) {
            if let Some((t0, _)) = obj.span(o, d) {
                hit = hit.min(t0);
            }
        }
        // Grass in front of it scatters the ray: an exponential free path per patch.
        for obj in self.objects.iter().filter(|o| o.class.is_pliable()) {
            if let Some((t0, t1)) = obj.span(o, d) {
                if t0 < hit {
                    let free = -(1.0 - rng.next_f64()).ln() / obj.density;
                    if t0 + free < t1.min(hit) {
                        hit = t0 + free;
                    }
                }
            }
        }
        (hit <= max_range).then_some(hit)
    }

    /// The true class of the object under the ground point `(x, y)` (robot frame), if any.
    pub fn class_at(&self, x: f64, y: f64) -> Option<VegetationClass> {
        self.objects
            .iter()
            .find(|o| (x - o.at[0]).hypot(y - o.at[1]) <= o.radius)
            .map(|o| o.class)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trunk_distance_and_misses() {
        let scene = DemoScene {
            objects: vec![SceneObject::tree([5.0, 0.0], 0.25, 6.0)],
        };
        let lidar = DemoLidar {
            rings: 1,
            azimuths: 4,
            half_fov: 0.0,
            ..DemoLidar::default()
        };
        let cloud = scene.scan(&lidar, &mut SplitMix64::new(1));
        assert_eq!(cloud.len(), 4);
        assert!((cloud[0][0] - 4.75).abs() < 1e-5);
        assert!(cloud[1][0].is_nan());
    }

    #[test]
    fn dense_grass_returns_nearer_than_sparse() {
        let lidar = DemoLidar {
            rings: 1,
            azimuths: 3600,
            half_fov: 0.0,
            ..DemoLidar::default()
        };
        let mean = |dense| {
            let scene = DemoScene {
                objects: vec![SceneObject::grass([0.0, 0.0], 3.0, 1.0, dense)],
            };
            let c = scene.scan(&lidar, &mut SplitMix64::new(3));
            let r: Vec<f32> = c
                .iter()
                .filter(|p| !p[0].is_nan())
                .map(|p| p[0].hypot(p[1]))
                .collect();
            (r.len(), r.iter().sum::<f32>() / r.len() as f32)
        };
        let ((nd, rd), (ns, rs)) = (mean(true), mean(false));
        assert!(nd >= ns && rd < rs, "{nd} {rd} {ns} {rs}");
    }
}
