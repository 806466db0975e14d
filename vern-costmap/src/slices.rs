//! Lidar slices `C_low`, `C_mid`, `C_high` and the critical-obstacle map `C_crit`
//! (VERN, Sec. V-A, Eqs. 1-2).
//!
//! Points of a cloud in the robot frame (or three 2D scans) are binned by height into three
//! bands, below, at and above the lidar's mount height, and counted per cell; a cell of a band
//! is 100 when at least `min_hits` points fall in it, else 0. `C_crit` is the sum of the three
//! maps, in {0, 100, 200, 300}. Points that are NaN or infinite, that lie on the robot's own
//! body or inside the lidar's minimum range, or that fall off the grid or outside every band
//! are skipped and counted in [`SliceStats`]; they never mark a cell. Only marking is done, no
//! ray-traced clearing, so rings that share azimuths never erase each other's returns.

use nalgebra::Point2;
use vern_core::{Body, Grid, GridGeometry};

use crate::error::{CostmapError, Result, finite};

/// A height band `[z_min, z_max)` in the robot frame, m.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Band {
    /// Lowest height, inclusive, m.
    pub z_min: f32,
    /// Highest height, exclusive, m.
    pub z_max: f32,
}

impl Band {
    /// The band `[z_min, z_max)`.
    pub const fn new(z_min: f32, z_max: f32) -> Self {
        Self { z_min, z_max }
    }

    /// `true` when `z` lies in the band.
    #[inline]
    pub fn contains(&self, z: f32) -> bool {
        z >= self.z_min && z < self.z_max
    }
}

/// Where the lidar sits on the robot and how near it returns nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LidarMount {
    /// The lidar's position in the robot frame, m (default: `[0.0, 0.0, 0.9]`, on a Spot's
    /// back).
    pub sensor: [f32; 3],
    /// The lidar's minimum range: nearer points are dropped, m (default: `0.3`).
    pub min_range: f32,
}

impl Default for LidarMount {
    fn default() -> Self {
        Self {
            sensor: [0.0, 0.0, 0.9],
            min_range: 0.3,
        }
    }
}

impl LidarMount {
    /// Checks every field.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`] for a position that is not finite or a minimum range
    /// that is negative or NaN.
    pub fn validate(&self) -> Result<()> {
        for v in self.sensor {
            finite("lidar.sensor", v as f64)?;
        }
        if !self.min_range.is_finite() || self.min_range < 0.0 {
            return Err(CostmapError::from(vern_core::ConfigViolation::new(
                "lidar.min_range",
                self.min_range as f64,
                "must be finite and >= 0",
            )));
        }
        Ok(())
    }
}

/// The robot's own body and the lidar's blind zone, whose points are dropped before slicing
/// (as Nav2 clears the footprint): built from the robot's [`Body`] and its [`LidarMount`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfFilter {
    /// Half the body's length along x, m.
    pub half_length: f32,
    /// Half the body's width along y, m.
    pub half_width: f32,
    /// The body's height: points over the footprint below it are the robot, m.
    pub height: f32,
    /// The lidar's position in the robot frame, m.
    pub sensor: [f32; 3],
    /// The lidar's minimum range: nearer points are dropped, m.
    pub min_range: f32,
}

impl SelfFilter {
    /// A filter that drops nothing.
    pub const NONE: SelfFilter = SelfFilter {
        half_length: 0.0,
        half_width: 0.0,
        height: 0.0,
        sensor: [0.0, 0.0, 0.0],
        min_range: 0.0,
    };

    /// The filter of a robot of `body` carrying `lidar`: the footprint's box up to the body's
    /// height, and the lidar's minimum range.
    ///
    /// # Examples
    /// ```
    /// use vern_core::Body;
    /// use vern_costmap::{LidarMount, SelfFilter};
    /// let f = SelfFilter::new(&Body::spot(), &LidarMount::default());
    /// assert!(f.drops(0.5, 0.2, 0.4)); // on the body
    /// assert!(!f.drops(0.7, 0.0, 0.4)); // just ahead of it
    /// ```
    pub fn new(body: &Body, lidar: &LidarMount) -> Self {
        let (half_length, half_width) = body.half_extents();
        Self {
            half_length: half_length as f32,
            half_width: half_width as f32,
            height: body.height as f32,
            sensor: lidar.sensor,
            min_range: lidar.min_range,
        }
    }

    /// `true` when the point is the robot itself or too close to the lidar.
    #[inline]
    pub fn drops(&self, x: f32, y: f32, z: f32) -> bool {
        let on_body = x.abs() <= self.half_length && y.abs() <= self.half_width && z <= self.height;
        let (dx, dy, dz) = (x - self.sensor[0], y - self.sensor[1], z - self.sensor[2]);
        on_body || dx * dx + dy * dy + dz * dz < self.min_range * self.min_range
    }
}

/// How points become the three slices.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct SliceConfig {
    /// Band of `C_low`, below the lidar, m (default: `[0.05, 0.5)`: a 0.1-0.5 m bush shows here
    /// only; ground returns below 5 cm are not obstacles).
    pub low: Band,
    /// Band of `C_mid`, at the lidar's height, m (default: `[0.5, 1.0)`, from the tallest bush
    /// to just above a 0.9 m mount: tall grass and everything taller).
    pub mid: Band,
    /// Band of `C_high`, above the lidar, m (default: `[1.55, 3.0)`: above the tallest grass, so
    /// only trees, people and walls show here).
    pub high: Band,
    /// Points of a band in a cell that make it an obstacle (default: `1`).
    pub min_hits: u16,
    /// The lidar's mount and minimum range (default: [`LidarMount::default`]); with the
    /// robot's [`Body`] it makes the [`SelfFilter`].
    pub lidar: LidarMount,
}

impl Default for SliceConfig {
    fn default() -> Self {
        Self {
            low: Band::new(0.05, 0.5),
            mid: Band::new(0.5, 1.0),
            high: Band::new(1.55, 3.0),
            min_hits: 1,
            lidar: LidarMount::default(),
        }
    }
}

impl SliceConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`] naming the field: a band that is not finite or has
    /// `z_min >= z_max`, `min_hits` of 0, a lidar mount as [`LidarMount::validate`].
    pub fn validate(&self) -> Result<()> {
        for (name, band) in [("low", self.low), ("mid", self.mid), ("high", self.high)] {
            finite(name, band.z_min as f64)?;
            finite(name, band.z_max as f64)?;
            if band.z_min >= band.z_max {
                return Err(CostmapError::from(vern_core::ConfigViolation::new(
                    name,
                    band.z_min as f64,
                    "band needs z_min < z_max",
                )));
            }
        }
        if self.min_hits == 0 {
            return Err(CostmapError::from(vern_core::ConfigViolation::new(
                "min_hits",
                0.0,
                "must be at least 1",
            )));
        }
        self.lidar.validate()?;
        Ok(())
    }
}

/// What happened to the points of one slicing call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SliceStats {
    /// Points (or scan rays) handed in.
    pub points: usize,
    /// Skipped: a coordinate (or range) was NaN or infinite, or a range was outside the scan's
    /// limits.
    pub non_finite: usize,
    /// Skipped: on the robot's body or inside the lidar's minimum range.
    pub self_filtered: usize,
    /// Skipped: outside every band (ground returns, overhanging canopy above the high band).
    pub out_of_band: usize,
    /// Skipped: off the grid.
    pub out_of_grid: usize,
    /// Counted into a band's cell.
    pub used: usize,
}

/// The three binary slices of one frame, {0, 100} each, on one geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Slices {
    /// `C_low`: obstacles of every height.
    pub low: Grid<f32>,
    /// `C_mid`: obstacles at the lidar's height.
    pub mid: Grid<f32>,
    /// `C_high`: obstacles above it.
    pub high: Grid<f32>,
}

impl Slices {
    /// Three empty slices of `geometry`.
    pub fn new(geometry: GridGeometry) -> Self {
        let empty = Grid::new(geometry, 0.0);
        Self {
            low: empty.clone(),
            mid: empty.clone(),
            high: empty,
        }
    }

    /// The geometry the slices share.
    pub fn geometry(&self) -> &GridGeometry {
        self.low.geometry()
    }

    /// `C_crit = C_high + C_mid + C_low` cell by cell, into `out`.
    ///
    /// # Errors
    /// [`CostmapError::GeometryMismatch`] when `out` or a slice has another geometry.
    pub fn crit_into(&self, out: &mut Grid<f32>) -> Result<()> {
        for g in [&self.mid, &self.high, &*out] {
            if g.geometry() != self.low.geometry() {
                return Err(CostmapError::GeometryMismatch {
                    expected: self.low.geometry().to_string(),
                    got: g.geometry().to_string(),
                });
            }
        }
        self.sum_into(out.data_mut());
        Ok(())
    }

    /// `C_low + C_mid + C_high` into `out`, cell by cell (the caller checked the sizes).
    fn sum_into(&self, out: &mut [f32]) {
        for (((c, l), m), h) in out
            .iter_mut()
            .zip(self.low.data())
            .zip(self.mid.data())
            .zip(self.high.data())
        {
            *c = l + m + h;
        }
    }

    /// `C_crit` as a new grid.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Cell, GridGeometry};
    /// let mut s = vern_costmap::Slices::new(GridGeometry::centered(4, 4, 0.5).unwrap());
    /// for layer in [&mut s.low, &mut s.mid, &mut s.high] {
    ///     *layer.get_mut(Cell::new(1, 1)).unwrap() = 100.0;
    /// }
    /// assert_eq!(s.crit().get(Cell::new(1, 1)), Some(&300.0));
    /// ```
    pub fn crit(&self) -> Grid<f32> {
        let mut out = Grid::new(*self.low.geometry(), 0.0);
        self.sum_into(out.data_mut());
        out
    }
}

/// A borrowed PointCloud2-style buffer: `point_step` bytes a point, little- or big-endian
/// `f32` x, y, z at the given byte offsets, in the robot frame.
#[derive(Clone, Copy, Debug)]
pub struct PointCloud2View<'a> {
    data: &'a [u8],
    point_step: usize,
    offsets: [usize; 3],
    big_endian: bool,
}

impl<'a> PointCloud2View<'a> {
    /// Wraps `data` (`sensor_msgs/PointCloud2`'s `data`, `point_step`, the `offset` of the x, y
    /// and z fields, and `is_bigendian`).
    ///
    /// # Errors
    /// [`CostmapError::CloudLayout`] when a field does not fit inside the step;
    /// [`CostmapError::TruncatedCloud`] when the buffer is not a whole number of points.
    ///
    /// # Examples
    /// ```
    /// // Two points of 16 bytes: x, y, z, intensity.
    /// let mut data = Vec::new();
    /// for p in [[1.0f32, 0.0, 0.3, 9.0], [2.0, 1.0, 0.7, 9.0]] {
    ///     for v in p { data.extend_from_slice(&v.to_le_bytes()); }
    /// }
    /// let cloud = vern_costmap::PointCloud2View::new(&data, 16, [0, 4, 8], false).unwrap();
    /// assert_eq!(cloud.len(), 2);
    /// assert_eq!(cloud.point(1), Some([2.0, 1.0, 0.7]));
    /// assert_eq!(cloud.point(usize::MAX / 16), None);
    /// ```
    pub fn new(
        data: &'a [u8],
        point_step: usize,
        offsets: [usize; 3],
        big_endian: bool,
    ) -> Result<Self> {
        let fits = offsets
            .iter()
            .all(|&o| o.checked_add(4).is_some_and(|end| end <= point_step));
        if point_step == 0 || !fits {
            return Err(CostmapError::CloudLayout {
                point_step,
                x_offset: offsets[0],
                y_offset: offsets[1],
                z_offset: offsets[2],
            });
        }
        if !data.len().is_multiple_of(point_step) {
            return Err(CostmapError::TruncatedCloud {
                len: data.len(),
                point_step,
            });
        }
        Ok(Self {
            data,
            point_step,
            offsets,
            big_endian,
        })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.data.len() / self.point_step
    }

    /// `true` when the cloud holds no point.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Point `i` as `[x, y, z]`, `None` past the end.
    pub fn point(&self, i: usize) -> Option<[f32; 3]> {
        let start = i.checked_mul(self.point_step)?;
        let p = self.data.get(start..start.checked_add(self.point_step)?)?;
        let read = |o: usize| {
            let b = [p[o], p[o + 1], p[o + 2], p[o + 3]];
            if self.big_endian {
                f32::from_be_bytes(b)
            } else {
                f32::from_le_bytes(b)
            }
        };
        Some([
            read(self.offsets[0]),
            read(self.offsets[1]),
            read(self.offsets[2]),
        ])
    }

    /// The points in order.
    pub fn points(&self) -> impl Iterator<Item = [f32; 3]> + '_ {
        (0..self.len()).filter_map(move |i| self.point(i))
    }
}

/// A borrowed 2D laser scan in a plane parallel to the ground (`sensor_msgs/LaserScan`), with
/// the scanner's position in the robot frame.
#[derive(Clone, Copy, Debug)]
pub struct LaserScan<'a> {
    /// Ranges, m; NaN, infinite ("no return") and out-of-limit values are skipped.
    pub ranges: &'a [f32],
    /// Angle of the first ray, rad, counter-clockwise from x.
    pub angle_min: f32,
    /// Angle between rays, rad.
    pub angle_increment: f32,
    /// Shortest valid range, m.
    pub range_min: f32,
    /// Longest valid range, m.
    pub range_max: f32,
    /// The scanner's position in the robot frame, m; z is the scan plane's height.
    pub origin: [f32; 3],
}

/// Bins points into the three slices: counts per band and cell, reused from frame to frame.
#[derive(Clone, Debug)]
pub struct LidarSlicer {
    config: SliceConfig,
    filter: SelfFilter,
    geometry: GridGeometry,
    /// Hits per band and cell, band-major.
    counts: Vec<u16>,
}

impl LidarSlicer {
    /// A slicer for `geometry` (the egocentric grid, centred on the robot) of a robot of
    /// `body`, whose own points it drops.
    ///
    /// # Errors
    /// As [`SliceConfig::validate`] and [`Body::validate`].
    pub fn new(config: SliceConfig, geometry: GridGeometry, body: &Body) -> Result<Self> {
        config.validate()?;
        body.validate()?;
        let n = geometry.len();
        Ok(Self {
            filter: SelfFilter::new(body, &config.lidar),
            config,
            geometry,
            counts: vec![0; 3 * n],
        })
    }

    /// The filter of the robot's own points and the lidar's blind zone.
    pub fn self_filter(&self) -> &SelfFilter {
        &self.filter
    }

    /// The configuration.
    pub fn config(&self) -> &SliceConfig {
        &self.config
    }

    /// The grid geometry.
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// Slices `points` (`[x, y, z]`, robot frame, m) into `out`.
    ///
    /// # Errors
    /// [`CostmapError::GeometryMismatch`] when `out` has another geometry; bad points are never
    /// an error, they are skipped and counted.
    ///
    /// # Examples
    /// ```
    /// use vern_core::GridGeometry;
    /// use vern_costmap::{LidarSlicer, SliceConfig, Slices};
    /// let geometry = GridGeometry::centered(200, 200, 0.05)?;
    /// let mut slicer = LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot())?;
    /// let mut slices = Slices::new(geometry);
    /// // A bush 2 m ahead (0.3 m), a tree trunk 3 m ahead (seen at three heights), a NaN.
    /// let cloud = [[2.0, 0.0, 0.3], [3.0, 1.0, 0.3], [3.0, 1.0, 0.7], [3.0, 1.0, 2.0], [f32::NAN, 0.0, 0.3]];
    /// let stats = slicer.slice(&cloud, &mut slices)?;
    /// assert_eq!((stats.used, stats.non_finite), (4, 1));
    /// let crit = slices.crit();
    /// assert_eq!(crit.value_at(nalgebra::Point2::new(2.0, 0.0)), Some(&100.0));
    /// assert_eq!(crit.value_at(nalgebra::Point2::new(3.0, 1.0)), Some(&300.0));
    /// # Ok::<(), vern_costmap::CostmapError>(())
    /// ```
    pub fn slice(&mut self, points: &[[f32; 3]], out: &mut Slices) -> Result<SliceStats> {
        self.slice_iter(points.iter().copied(), out)
    }

    /// Slices the points of a PointCloud2-style buffer into `out`.
    ///
    /// # Errors
    /// As [`LidarSlicer::slice`].
    pub fn slice_cloud2(
        &mut self,
        cloud: &PointCloud2View<'_>,
        out: &mut Slices,
    ) -> Result<SliceStats> {
        self.slice_iter(cloud.points(), out)
    }

    /// Slices points from any iterator into `out`.
    ///
    /// # Errors
    /// As [`LidarSlicer::slice`].
    pub fn slice_iter(
        &mut self,
        points: impl IntoIterator<Item = [f32; 3]>,
        out: &mut Slices,
    ) -> Result<SliceStats> {
        self.check(out)?;
        let cfg = self.config;
        let filter = self.filter;
        let g = self.geometry;
        let (ox, oy, inv) = (g.origin().x, g.origin().y, 1.0 / g.resolution());
        let (w, h, n) = (g.width() as f64, g.height() as f64, g.len());
        let mut stats = SliceStats::default();
        for [x, y, z] in points {
            stats.points += 1;
            // Most points of a cloud are ground or no-return (NaN): the band test comes first
            // and sends them off the hot path; NaN fails every comparison.
            let band = if cfg.low.contains(z) {
                0
            } else if cfg.mid.contains(z) {
                n
            } else if cfg.high.contains(z) {
                2 * n
            } else {
                if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                    stats.non_finite += 1;
                } else if filter.drops(x, y, z) {
                    stats.self_filtered += 1;
                } else {
                    stats.out_of_band += 1;
                }
                continue;
            };
            if !(x.is_finite() && y.is_finite()) {
                stats.non_finite += 1;
                continue;
            }
            if filter.drops(x, y, z) {
                stats.self_filtered += 1;
                continue;
            }
            let fx = (x as f64 - ox) * inv;
            let fy = (y as f64 - oy) * inv;
            if fx >= 0.0 && fx < w && fy >= 0.0 && fy < h {
                let c = &mut self.counts[band + fy as usize * g.width() + fx as usize];
                *c = c.saturating_add(1);
                stats.used += 1;
            } else {
                stats.out_of_grid += 1;
            }
        }
        self.threshold(out);
        Ok(stats)
    }

    /// Slices three 2D scans, one a band: `low` marks `C_low`, `mid` marks `C_mid`, `high` marks
    /// `C_high` (each scan's plane is taken to be in its band, whatever its origin's z).
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`] for a scan whose `angle_min` or `angle_increment` is not
    /// finite, or whose limits are NaN; [`CostmapError::GeometryMismatch`] as
    /// [`LidarSlicer::slice`]. Bad ranges are skipped and counted.
    pub fn slice_scans(
        &mut self,
        low: &LaserScan<'_>,
        mid: &LaserScan<'_>,
        high: &LaserScan<'_>,
        out: &mut Slices,
    ) -> Result<SliceStats> {
        self.check(out)?;
        for scan in [low, mid, high] {
            finite("angle_min", scan.angle_min as f64)?;
            finite("angle_increment", scan.angle_increment as f64)?;
            if scan.range_min.is_nan() || scan.range_max.is_nan() {
                return Err(CostmapError::from(vern_core::ConfigViolation::new(
                    "range_min/range_max",
                    f64::NAN,
                    "scan limits must not be NaN",
                )));
            }
            for v in scan.origin {
                finite("scan origin", v as f64)?;
            }
        }
        let mut stats = SliceStats::default();
        let filter = self.filter;
        for (band, scan) in [low, mid, high].into_iter().enumerate() {
            for (k, &r) in scan.ranges.iter().enumerate() {
                stats.points += 1;
                // `inf` is "no return": skipped, like NaN and out-of-limit ranges.
                if !(r.is_finite() && r >= scan.range_min && r <= scan.range_max) {
                    stats.non_finite += 1;
                    continue;
                }
                let a = scan.angle_min as f64 + k as f64 * scan.angle_increment as f64;
                let x = scan.origin[0] as f64 + r as f64 * a.cos();
                let y = scan.origin[1] as f64 + r as f64 * a.sin();
                if filter.drops(x as f32, y as f32, scan.origin[2]) {
                    stats.self_filtered += 1;
                    continue;
                }
                match self.geometry.index_of(Point2::new(x, y)) {
                    Some(i) => {
                        let c = &mut self.counts[band * self.geometry.len() + i];
                        *c = c.saturating_add(1);
                        stats.used += 1;
                    }
                    None => stats.out_of_grid += 1,
                }
            }
        }
        self.threshold(out);
        Ok(stats)
    }

    fn check(&self, out: &Slices) -> Result<()> {
        for g in [&out.low, &out.mid, &out.high] {
            if *g.geometry() != self.geometry {
                return Err(CostmapError::GeometryMismatch {
                    expected: self.geometry.to_string(),
                    got: g.geometry().to_string(),
                });
            }
        }
        Ok(())
    }

    /// Writes the layers from the counts and zeroes the counts for the next call in the same
    /// pass (the counts are all zero between calls).
    fn threshold(&mut self, out: &mut Slices) {
        let min = self.config.min_hits;
        let n = self.geometry.len();
        for (counts, layer) in
            self.counts
                .chunks_exact_mut(n)
                .zip([&mut out.low, &mut out.mid, &mut out.high])
        {
            for (v, c) in layer.data_mut().iter_mut().zip(counts.iter_mut()) {
                *v = if *c >= min { 100.0 } else { 0.0 };
                *c = 0;
            }
        }
    }
}
