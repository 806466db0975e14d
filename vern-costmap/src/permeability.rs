//! Impermeable cells: solids told from grass by the rays that pass through a cell.
//!
//! A solid (a trunk, a person, a bush) ends every ray that reaches it; grass lets some
//! through. [`Permeability`] keeps, for every cell of a window in odom around the robot, how
//! many rays ended in it within a height band (hits) and how many crossed it within that band
//! and ended farther on (passes), both fading by a factor a scan, and calls a cell impermeable
//! when its hits reach `min_hits`, make at least `min_share` of the rays that reached it, and
//! a neighbouring cell qualifies too. This is free-space ray tracing, as the obstacle layers
//! of Nav2's costmap_2d clear cells, turned into evidence of a solid.
//!
//! It finds what the ring-based detectors miss: a person or trunk seen through the last
//! decimetres of a grass patch, whose returns come in broken runs that
//! [`ContinuousSurfaces`](crate::ContinuousSurfaces) never joins.
//!
//! Its limit: it separates grass from solids only where a grass cell ends a different share
//! of the rays from scan to scan. Blades that stand still end the same rays again: from a
//! robot standing or walking slowly in dense grass, the blades of a cell and of its
//! neighbour sometimes fill the gaps that nearer blades leave, and both look as impermeable
//! as a trunk for as long as the view holds. The [`SolidLayer`](crate::SolidLayer) therefore
//! leaves it off by default. It cannot find a bush deep inside taller dense grass either: the
//! rays that reach such a bush are too few.
//!
//! The cloud must be levelled (a gravity-aligned base frame, z up from the ground) and hold
//! only returns: a ray with no return carries no pass.

use vern_core::{Odom, Point2, Pose2};

use crate::error::{CostmapError, Result, finite, in_unit_interval, positive, valid_band};
use crate::slices::{Band, SelfFilter};

/// How impermeable cells are found.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct PermeabilityConfig {
    /// The height band whose hits and passes count, robot frame, m (default: 0.06-1.2, as
    /// [`ContinuousConfig`](crate::ContinuousConfig)'s band: above the ground's range noise,
    /// below the canopies).
    pub band: Band,
    /// Side of a cell, m (default: `0.1`: on average a dense-grass cell, 0.25 m of free path,
    /// ends a third of the rays that cross it).
    pub cell: f64,
    /// Rays are followed this far from the sensor, horizontally, m; returns beyond it are no
    /// hits (default: `3.0`).
    pub max_range: f32,
    /// Factor each cell's hits and passes fade by every scan (default: `0.95`: evidence of
    /// about the last 20 scans, 2 s at 10 Hz).
    pub decay: f32,
    /// Faded hits an impermeable cell needs (default: `30`): few rays reach a cell deep in
    /// grass, and a handful of them can all end in it.
    pub min_hits: f32,
    /// Share of the rays that reached the cell that ended in it, in (0, 1] (default: `0.9`:
    /// a solid ends all of them, range noise moves a few returns into the next cell).
    pub min_share: f32,
    /// Of a qualifying cell's eight neighbours, how many must qualify too before it is
    /// reported (default: `1`). The solids this must find (a trunk, a person, a bush) are
    /// 0.2 m across or more and show as two or more neighbouring cells; a single cell
    /// alone is a tuft or two of grass that happen to fill it, and grass that stands still
    /// fills it scan after scan.
    pub min_neighbours: u8,
}

impl Default for PermeabilityConfig {
    fn default() -> Self {
        Self {
            band: Band::new(0.06, 1.2),
            cell: 0.1,
            max_range: 3.0,
            decay: 0.95,
            min_hits: 30.0,
            min_share: 0.9,
            min_neighbours: 1,
        }
    }
}

impl PermeabilityConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`] for an empty or non-finite band, a cell, range or
    /// `min_hits` that is not finite and positive, or a `decay` or `min_share` outside
    /// (0, 1].
    pub fn validate(&self) -> Result<()> {
        valid_band(self.band)?;
        positive("cell", self.cell)?;
        positive("max_range", self.max_range as f64)?;
        in_unit_interval("decay", self.decay as f64)?;
        positive("min_hits", self.min_hits as f64)?;
        in_unit_interval("min_share", self.min_share as f64)?;
        if self.max_range as f64 / self.cell > 2000.0 {
            return Err(CostmapError::from(vern_core::ConfigViolation::new(
                "max_range",
                self.max_range as f64,
                "must be at most 2000 cells",
            )));
        }
        Ok(())
    }
}

/// Finds impermeable cells in a window in odom around the robot, scan by scan.
///
/// # Examples
/// A wall 2 m ahead ends every ray that reaches it; grass in front of it on the left lets
/// most rays through:
/// ```
/// use vern_core::{Body, Odom, Pose2};
/// use vern_costmap::{LidarMount, Permeability, PermeabilityConfig, SelfFilter};
/// let filter = SelfFilter::new(&Body::spot(), &LidarMount::default());
/// let mut p = Permeability::new(PermeabilityConfig::default(), filter)?;
/// let mut cloud = Vec::new();
/// for k in 0..40 {
///     let y = -1.0 + k as f32 * 0.05;
///     cloud.push([2.02, y, 0.3]); // the wall, at x = 2 m
///     cloud.push([2.02, y, 0.8]);
/// }
/// let mut found = Vec::new();
/// for _ in 0..20 {
///     p.update(&cloud, Pose2::<Odom>::new(0.0, 0.0, 0.0), &mut found)?;
/// }
/// assert!(!found.is_empty());
/// assert!(found.iter().all(|c| (c[0] - 2.05).abs() < 0.06));
/// # Ok::<(), vern_costmap::CostmapError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Permeability {
    config: PermeabilityConfig,
    filter: SelfFilter,
    /// Cells along one side of the square window.
    side: i64,
    /// Odom cell index of the window's first cell, once a scan has placed it.
    origin: Option<(i64, i64)>,
    hits: Vec<f32>,
    passes: Vec<f32>,
    scratch: Vec<f32>,
}

impl Permeability {
    /// A detector with `config` on a robot whose own points and blind zone `filter` drops;
    /// its rays start at the filter's sensor, and its window holds `2 * max_range` and a
    /// margin.
    ///
    /// # Errors
    /// As [`PermeabilityConfig::validate`]; [`CostmapError::InvalidConfig`] for a sensor
    /// position that is not finite.
    pub fn new(config: PermeabilityConfig, filter: SelfFilter) -> Result<Self> {
        config.validate()?;
        for v in filter.sensor {
            finite("sensor", v as f64)?;
        }
        let o = filter.sensor;
        let reach = config.max_range as f64 + (o[0] as f64).hypot(o[1] as f64);
        let side = 2 * (reach / config.cell).ceil() as i64 + 4;
        let n = (side * side) as usize;
        Ok(Self {
            config,
            filter,
            side,
            origin: None,
            hits: vec![0.0; n],
            passes: vec![0.0; n],
            scratch: vec![0.0; n],
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PermeabilityConfig {
        &self.config
    }

    /// Forgets every hit and pass.
    pub fn reset(&mut self) {
        self.origin = None;
        self.hits.fill(0.0);
        self.passes.fill(0.0);
    }

    /// The faded hits and passes of the cell holding odom point `(x, y)`; `None` outside the
    /// window.
    pub fn evidence_at(&self, x: f64, y: f64) -> Option<(f32, f32)> {
        let c = self.config.cell;
        let k = self.index((x / c).floor() as i64, (y / c).floor() as i64)?;
        Some((self.hits[k], self.passes[k]))
    }

    fn index(&self, i: i64, j: i64) -> Option<usize> {
        let (oi, oj) = self.origin?;
        let (a, b) = (i - oi, j - oj);
        // Negative offsets wrap to large unsigned ones.
        let side = self.side as u64;
        ((a as u64) < side && (b as u64) < side).then(|| (b * self.side + a) as usize)
    }

    /// Centres the window on the robot's cell, keeping the evidence of the cells both windows
    /// hold.
    fn recentre(&mut self, pose: Pose2<Odom>) {
        let c = self.config.cell;
        let half = self.side / 2;
        let new = (
            (pose.x / c).floor() as i64 - half,
            (pose.y / c).floor() as i64 - half,
        );
        let Some(old) = self.origin.replace(new) else {
            return;
        };
        if old == new {
            return;
        }
        let (di, dj) = (new.0 - old.0, new.1 - old.1);
        let side = self.side;
        for grid in [&mut self.hits, &mut self.passes] {
            self.scratch.fill(0.0);
            for b in 0..side {
                let ob = b + dj;
                if !(0..side).contains(&ob) {
                    continue;
                }
                // Columns a of the new window that the old one holds, at a + di.
                let a0 = (-di).max(0);
                let a1 = (side - di).min(side);
                if a0 >= a1 {
                    continue;
                }
                let dst = (b * side + a0) as usize;
                let src = (ob * side + a0 + di) as usize;
                let len = (a1 - a0) as usize;
                self.scratch[dst..dst + len].copy_from_slice(&grid[src..src + len]);
            }
            core::mem::swap(grid, &mut self.scratch);
        }
    }

    /// Adds one scan (points in the robot frame of a robot at `pose`), then writes the
    /// centres of every impermeable cell (robot frame, m) into `out` (cleared first) and
    /// returns how many it wrote. Non-finite points and those the self filter drops are
    /// skipped.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`] for a non-finite pose (field `pose`).
    pub fn update(
        &mut self,
        points: &[[f32; 3]],
        pose: Pose2<Odom>,
        out: &mut Vec<[f32; 2]>,
    ) -> Result<usize> {
        out.clear();
        if !pose.is_finite() {
            return Err(CostmapError::from(vern_core::ConfigViolation::new(
                "pose",
                f64::NAN,
                "must be finite",
            )));
        }
        self.recentre(pose);
        let decay = self.config.decay;
        for v in self.hits.iter_mut().chain(self.passes.iter_mut()) {
            *v *= decay;
        }
        let c = self.config;
        let inv = 1.0 / c.cell;
        let (to_odom, to_robot) = (pose.costmap_to_frame(), pose.frame_to_costmap());
        let to_odom = |x: f32, y: f32| {
            let q = to_odom.apply(Point2::new(x as f64, y as f64));
            (q.x, q.y)
        };
        let filter = self.filter;
        let o = filter.sensor;
        let (ox, oy) = to_odom(o[0], o[1]);
        let max_range = c.max_range as f64;
        for p in points {
            let finite = p[0].is_finite() && p[1].is_finite() && p[2].is_finite();
            if !finite || filter.drops(p[0], p[1], p[2]) {
                continue;
            }
            let (lo, hi) = band_interval(o[2], p[2], c.band);
            let (px, py) = to_odom(p[0], p[1]);
            // The robot frame's length, with no call into libm's hypot.
            let (rx, ry) = ((p[0] - o[0]) as f64, (p[1] - o[1]) as f64);
            let len = (rx * rx + ry * ry).sqrt();
            let in_range = len <= max_range;
            let hit = in_range && c.band.contains(p[2]);
            let hi = if in_range {
                hi
            } else {
                hi.min(max_range / len)
            };
            if lo >= hi && !hit {
                continue;
            }
            let a = (ox + lo * (px - ox), oy + lo * (py - oy));
            let b = (ox + hi * (px - ox), oy + hi * (py - oy));
            self.trace((a.0 * inv, a.1 * inv), (b.0 * inv, b.1 * inv), hit);
        }
        let side = self.side;
        let Some((oi, oj)) = self.origin else {
            return Ok(0);
        };
        for (m, (&h, &q)) in self
            .scratch
            .iter_mut()
            .zip(self.hits.iter().zip(&self.passes))
        {
            *m = if h >= c.min_hits && h >= c.min_share * (h + q) {
                1.0
            } else {
                0.0
            };
        }
        let mask = &self.scratch;
        let side_u = side as usize;
        for k in 0..mask.len() {
            if mask[k] == 0.0 {
                continue;
            }
            let (a, b) = (k % side_u, k / side_u);
            let mut neighbours = 0u8;
            for nb in b.saturating_sub(1)..(b + 2).min(side_u) {
                for na in a.saturating_sub(1)..(a + 2).min(side_u) {
                    if (na, nb) != (a, b) && mask[nb * side_u + na] != 0.0 {
                        neighbours += 1;
                    }
                }
            }
            if neighbours >= c.min_neighbours {
                let (i, j) = (oi + k as i64 % side, oj + k as i64 / side);
                let centre = Point2::new((i as f64 + 0.5) * c.cell, (j as f64 + 0.5) * c.cell);
                let r = to_robot.apply(centre);
                out.push([r.x as f32, r.y as f32]);
            }
        }
        Ok(out.len())
    }

    /// Walks the cells from `a` to `b` (in cells, odom), each once: a pass in every cell
    /// but the last, and in the last a hit when `hit`, else a pass.
    ///
    /// A cell-to-cell walk in fixed point (1/65536 of a cell): which edge the segment
    /// crosses next is decided by comparing integer products, so each step costs a few
    /// integer additions instead of waiting on floating-point ones.
    fn trace(&mut self, a: (f64, f64), b: (f64, f64), hit: bool) {
        const ONE: i64 = 1 << 16;
        // Truncation, not rounding (no call into libm): a point within 1/65536 of a cell's
        // edge may fall in its neighbour.
        let fixed = |v: f64| (v * ONE as f64) as i64;
        let (ax, ay, bx, by) = (fixed(a.0), fixed(a.1), fixed(b.0), fixed(b.1));
        // An arithmetic shift floors negative values too.
        let (i0, j0, i1, j1) = (ax >> 16, ay >> 16, bx >> 16, by >> 16);
        let (Some(first), Some(last)) = (self.index(i0, j0), self.index(i1, j1)) else {
            // Only a window smaller than the range has rays that leave it; they carry no
            // evidence here.
            return;
        };
        // Both ends inside the window keep the whole walk inside: it stays in their
        // bounding box.
        let (dx, dy) = ((bx - ax).abs(), (by - ay).abs());
        let side = self.side as isize;
        let (step_i, step_j) = (
            if bx > ax { 1 } else { -1 },
            if by > ay { side } else { -side },
        );
        // Distance to the first edge crossed along each axis, scaled by the other axis'
        // extent, so that the smaller one is crossed first; an axis the segment does not
        // move along is never crossed.
        let edge = |p: i64, c: i64, up: bool| {
            if up {
                ((c + 1) << 16) - p
            } else {
                p - (c << 16)
            }
        };
        let never = i64::MAX / 2;
        let (mut ex, grow_x) = if dx == 0 {
            (never, 0)
        } else {
            (edge(ax, i0, bx > ax) * dy, ONE * dy)
        };
        let (mut ey, grow_y) = if dy == 0 {
            (never, 0)
        } else {
            (edge(ay, j0, by > ay) * dx, ONE * dx)
        };
        let steps = (i1 - i0).abs() + (j1 - j0).abs();
        let mut k = first as isize;
        // A local slice: its pointer and length stay in registers across the stores.
        let passes = self.passes.as_mut_slice();
        for _ in 0..steps {
            passes[k as usize] += 1.0;
            let along_x = ex < ey;
            k += if along_x { step_i } else { step_j };
            ex += if along_x { grow_x } else { 0 };
            ey += if along_x { 0 } else { grow_y };
        }
        // Rounding at a corner can end the walk beside the end cell; the end cell is what
        // the return's own cell is, so it gets the verdict.
        *if hit {
            &mut self.hits[last]
        } else {
            &mut self.passes[last]
        } += 1.0;
    }
}

/// The part `[lo, hi]` of the segment from height `z0` (t = 0) to `z1` (t = 1) that lies in
/// `band`; `lo >= hi` when none does.
fn band_interval(z0: f32, z1: f32, band: Band) -> (f64, f64) {
    if (z1 as f64 - z0 as f64).abs() < 1e-9 {
        return if band.contains(z0) {
            (0.0, 1.0)
        } else {
            (1.0, 0.0)
        };
    }
    let (z0, z1) = (z0 as f64, z1 as f64);
    let (lo_z, hi_z) = (band.z_min as f64, band.z_max as f64);
    let dz = z1 - z0;
    let (ta, tb) = ((lo_z - z0) / dz, (hi_z - z0) / dz);
    (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Spot's self filter, as the slicer's.
    fn spot() -> SelfFilter {
        SelfFilter::new(&vern_core::Body::spot(), &crate::LidarMount::default())
    }
    use proptest::prelude::*;

    fn origin() -> Pose2<Odom> {
        Pose2::new(0.0, 0.0, 0.0)
    }

    /// A fan of rays in the robot frame, `n` azimuths over `spread` rad around `+x`, each
    /// ending at `range(k)` at height `z`.
    fn fan(n: usize, spread: f32, z: f32, range: impl Fn(usize) -> f32) -> Vec<[f32; 3]> {
        (0..n)
            .map(|k| {
                let t = (k as f32 / (n - 1) as f32 - 0.5) * spread;
                let r = range(k);
                [r * t.cos(), r * t.sin(), z]
            })
            .collect()
    }

    #[test]
    fn a_wall_is_impermeable_and_grass_in_front_of_it_is_not() {
        let mut p = Permeability::new(PermeabilityConfig::default(), spot()).unwrap();
        let mut found = Vec::new();
        // Each scan, a third of the rays end in the grass between 1.0 and 1.3 m, the rest at
        // the wall at 2 m.
        for scan in 0..20 {
            let cloud = fan(120, 0.3, 0.4, |k| {
                if (k + scan) % 3 == 0 {
                    1.0 + 0.3 * ((k * 7 + scan) % 10) as f32 / 10.0
                } else {
                    2.0
                }
            });
            p.update(&cloud, origin(), &mut found).unwrap();
        }
        assert!(!found.is_empty());
        // Every impermeable cell lies at the wall (the rays end just short of x = 2 m, at
        // the fan's edges a little nearer).
        for c in &found {
            assert!(c[0] > 1.8 && c[0] < 2.1, "{c:?}");
        }
        let (h, q) = p.evidence_at(1.15, 0.0).unwrap();
        assert!(
            q > h,
            "the grass cell lets more rays through than it stops: {h} {q}"
        );
    }

    #[test]
    fn few_hits_are_no_evidence() {
        let mut p = Permeability::new(PermeabilityConfig::default(), spot()).unwrap();
        let mut found = Vec::new();
        let cloud = fan(3, 0.01, 0.4, |_| 2.0);
        for _ in 0..3 {
            assert_eq!(p.update(&cloud, origin(), &mut found).unwrap(), 0);
        }
    }

    #[test]
    fn returns_outside_the_band_or_range_are_no_hits() {
        let mut p = Permeability::new(PermeabilityConfig::default(), spot()).unwrap();
        let mut found = Vec::new();
        let ground = fan(100, 0.2, 0.0, |_| 2.0);
        let canopy = fan(100, 0.2, 2.0, |_| 2.0);
        let far = fan(100, 0.2, 0.4, |_| 5.0);
        for _ in 0..20 {
            for cloud in [&ground, &canopy, &far] {
                assert_eq!(p.update(cloud, origin(), &mut found).unwrap(), 0);
            }
        }
        // The rays to the far returns passed through the cells within range.
        let (h, q) = p.evidence_at(2.5, 0.0).unwrap();
        assert!(h == 0.0 && q > 0.0);
    }

    #[test]
    fn evidence_stays_where_it_was_seen_as_the_robot_moves() {
        let mut p = Permeability::new(PermeabilityConfig::default(), spot()).unwrap();
        let mut found = Vec::new();
        // A wall at odom x = 2 m, seen from 0 m, then from 1.5 m and turned by 90 degrees.
        let wall = fan(120, 0.3, 0.4, |_| 2.0);
        for _ in 0..20 {
            p.update(&wall, origin(), &mut found).unwrap();
        }
        assert!(!found.is_empty());
        let moved = Pose2::new(0.5, 0.0, core::f64::consts::FRAC_PI_2);
        p.update(&[], moved, &mut found).unwrap();
        assert!(!found.is_empty());
        // In the turned robot's frame the wall lies to its right, 1.5 m off.
        for c in &found {
            assert!((c[1] + 1.5).abs() < 0.2 && c[0].abs() < 0.4, "{c:?}");
        }
        // Far enough, the window no longer holds it.
        p.update(&[], Pose2::new(20.0, 0.0, 0.0), &mut found)
            .unwrap();
        assert!(found.is_empty());
        assert_eq!(p.evidence_at(2.0, 0.0), None);
    }

    #[test]
    fn bad_configurations_and_poses_are_refused() {
        for bad in [
            PermeabilityConfig {
                cell: 0.0,
                ..Default::default()
            },
            PermeabilityConfig {
                decay: 1.5,
                ..Default::default()
            },
            PermeabilityConfig {
                min_share: 0.0,
                ..Default::default()
            },
            PermeabilityConfig {
                band: Band::new(1.0, 0.5),
                ..Default::default()
            },
            PermeabilityConfig {
                max_range: 1e6,
                ..Default::default()
            },
        ] {
            assert!(Permeability::new(bad, spot()).is_err(), "{bad:?}");
        }
        let nan_sensor = SelfFilter {
            sensor: [f32::NAN, 0.0, 0.6],
            ..spot()
        };
        assert!(Permeability::new(PermeabilityConfig::default(), nan_sensor).is_err());
        let mut p = Permeability::new(PermeabilityConfig::default(), spot()).unwrap();
        let mut found = Vec::new();
        assert!(
            p.update(&[], Pose2::new(f64::NAN, 0.0, 0.0), &mut found)
                .is_err()
        );
        // Non-finite points are skipped.
        let cloud = [[f32::NAN, 0.0, 0.4], [2.0, f32::INFINITY, 0.4]];
        assert_eq!(p.update(&cloud, origin(), &mut found).unwrap(), 0);
    }

    proptest! {
        /// One ray adds one hit or pass to each cell it crosses in the band, and nothing
        /// elsewhere: the totals match the walk's length.
        #[test]
        fn one_ray_counts_each_cell_it_crosses_once(
            x in -2.9f32..2.9, y in -2.9f32..2.9, z in 0.07f32..1.1,
        ) {
            prop_assume!(x.hypot(y) < 2.9 && (x.abs() > 0.6 || y.abs() > 0.3));
            // A return on a cell's edge belongs to either cell, by rounding.
            let off_edge = |v: f32| {
                let f = (v as f64 / 0.1).rem_euclid(1.0);
                f > 1e-3 && f < 1.0 - 1e-3
            };
            prop_assume!(off_edge(x) && off_edge(y));
            let mut p = Permeability::new(PermeabilityConfig {
                decay: 1.0,
                ..Default::default()
            }, spot()).unwrap();
            let mut found = Vec::new();
            p.update(&[[x, y, z]], origin(), &mut found).unwrap();
            let hits: f32 = p.hits.iter().sum();
            let passes: f32 = p.passes.iter().sum();
            prop_assert_eq!(hits, 1.0);
            // From the sensor's cell (0, 0) to the return's, one cell a step.
            let (ei, ej) = ((x as f64 / 0.1).floor(), (y as f64 / 0.1).floor());
            prop_assert_eq!(passes as f64, ei.abs() + ej.abs());
            // The return's own cell holds the hit.
            let (h, _) = p.evidence_at(x as f64, y as f64).unwrap();
            prop_assert_eq!(h, 1.0);
        }
    }
}
