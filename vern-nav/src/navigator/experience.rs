//! Experience: camera tiles labelled by what the robot's body met on their ground later, and
//! the classifier's adaptation to them.
//!
//! A tile seen is kept pending with its features (what the classifier learns from) and the
//! pose it was seen from. It becomes experience when the body crosses its ground footprint
//! (most of the body inside it) and leaves it again, labelled by the resistance the legs felt
//! there, or when the robot bumps into a solid on its footprint. A tile whose footprint the
//! robot never reached fades from the pending list and adds nothing.
//!
//! The legs are sure of what stopped them and of grass that took their speed; grass that
//! took little may be sparse, or dense grass the body crossed at its thin edge. So a tile
//! crossed freely is kept as sparse grass only where the classifier did not call it dense:
//! where it called it sparse (the two agree) or a solid (the legs correct it).

use std::collections::VecDeque;

use vern_core::{
    Cell, Costmap, ExperiencedTile, Footprint, GridGeometry, Odom, Point2, Pose2,
    TileClassification, TileFeatures, Transform2, Twist2, UnsafeSpot, VegetationClass,
};
use vern_costmap::{SliceConfig, Slices, TileFootprints};

use super::NavigatorError;

/// How the navigator learns from its legs ([`NavigatorConfig::experience`]).
///
/// [`NavigatorConfig::experience`]: crate::NavigatorConfig::experience
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct ExperienceConfig {
    /// Experienced tiles kept a class to classify by, the oldest out first (default 32:
    /// twice the references a class the committed classifier was built with); as many
    /// again may be held out.
    pub per_class: usize,
    /// Every `held_out_every`-th tile of a class is held out to judge the calibration by
    /// rather than classify by (default 3).
    pub held_out_every: usize,
    /// Seen tiles waiting for the body, at most (default 256: a minute of four tiles every
    /// half second).
    pub pending: usize,
    /// A seen tile the body has not crossed for this long is dropped, s (default 30).
    pub pending_for: f64,
    /// The share of the body's outline that must lie on a tile's ground footprint for the
    /// body to be crossing it (default 0.5: most of the body).
    pub body_share: f64,
    /// The grass resisted, and is dense, when the robot lost more than this share of the
    /// commanded speed over its tile per metre of the grass's height; sparse grass resists
    /// less (default 0.3). The height is the top of the grass on the tile's footprint by the
    /// lidar when it was seen: an upper quantile of each cell's highest return below
    /// [`SliceConfig`]'s high band, or the top of the highest band the returns reach where
    /// too few cells hold one. Taller grass slows any robot more, so the same loss means
    /// sparser grass there. Calibrate it on the robot's own grass: it lies between the
    /// speed a metre of height of sparse grass takes and that of dense grass.
    ///
    /// [`SliceConfig`]: vern_costmap::SliceConfig
    pub drag_above: f64,
    /// Cycles commanded slower than this, m/s, tell nothing of resistance (default 0.2).
    pub min_command: f64,
    /// The classifier adapts at most once in this long, s, when experience has grown
    /// (default 10).
    pub adapt_period: f64,
    /// A bump within this of an earlier one is the same solid and adds no tile, m
    /// (default 0.6).
    pub same_solid: f64,
    /// A vertical surface the lidar found within this of a bump makes the solid a tree,
    /// otherwise a bush, m (default 0.5).
    pub trunk_radius: f64,
    /// Whether the classifier adapts; with `false` experience is only gathered (default
    /// true).
    pub adapt: bool,
}

impl Default for ExperienceConfig {
    fn default() -> Self {
        Self {
            per_class: 32,
            held_out_every: 3,
            pending: 256,
            pending_for: 30.0,
            body_share: 0.5,
            drag_above: 0.3,
            min_command: 0.2,
            adapt_period: 10.0,
            same_solid: 0.6,
            trunk_radius: 0.5,
            adapt: true,
        }
    }
}

impl ExperienceConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`NavigatorError::InvalidConfig`] for no tile a class or pending, a `held_out_every`
    /// below 2, a share outside `(0, 1]`, or a time or distance that is not finite and
    /// positive (`min_command` may be zero).
    pub fn validate(&self) -> Result<(), NavigatorError> {
        let at_least = |field: &'static str, v: usize, min: usize| {
            if v < min {
                Err(vern_core::ConfigViolation::new(
                    field,
                    v as f64,
                    if min == 1 {
                        "must be at least 1"
                    } else {
                        "must be at least 2 (one tile in two or fewer held out)"
                    },
                ))
            } else {
                Ok(())
            }
        };
        at_least("experience.per_class", self.per_class, 1)?;
        at_least("experience.pending", self.pending, 1)?;
        at_least("experience.held_out_every", self.held_out_every, 2)?;
        if !(self.body_share > 0.0 && self.body_share <= 1.0) {
            return Err(vern_core::ConfigViolation::new(
                "experience.body_share",
                self.body_share,
                "must be in (0, 1]",
            )
            .into());
        }
        vern_core::require_positive("experience.drag_above", self.drag_above)?;
        vern_core::require_positive("experience.pending_for", self.pending_for)?;
        vern_core::require_non_negative("experience.min_command", self.min_command)?;
        vern_core::require_positive("experience.adapt_period", self.adapt_period)?;
        vern_core::require_positive("experience.same_solid", self.same_solid)?;
        vern_core::require_positive("experience.trunk_radius", self.trunk_radius)?;
        Ok(())
    }
}

/// What the robot's body told of a tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Evidence {
    /// Crossed losing at most [`ExperienceConfig::drag_above`] of the commanded speed per
    /// metre of grass.
    Free,
    /// Crossed losing more: the grass resisted.
    Slowed,
    /// Crossed with an entrapment on the way.
    Caught,
    /// A bump into a solid on its footprint.
    Bump,
}

/// A tile the robot experienced.
#[derive(Clone, Debug, PartialEq)]
pub struct Experienced {
    /// Its row of [`TileClassifier::features`](vern_core::TileClassifier::features).
    pub features: Vec<f32>,
    /// The class its evidence gives it.
    pub class: VegetationClass,
    /// What the body met.
    pub evidence: Evidence,
    /// When it was seen, s (the navigator's clock), and which tile of that frame it was.
    pub seen_at: f64,
    /// The tile's index in the frame's grid.
    pub tile: usize,
    /// When the body's evidence came, s.
    pub time: f64,
    /// Held out to judge the calibration by, rather than classify by.
    pub held_out: bool,
}

/// A seen tile waiting for the body.
#[derive(Clone, Debug)]
struct Pending {
    features: Vec<f32>,
    tile: usize,
    /// The classifier's class for it.
    called: VegetationClass,
    /// The grass's height by the lidar when it was seen, m.
    grass_height: f64,
    /// Odom into the egocentric frame it was seen in.
    to_seen: Transform2<Odom, Costmap>,
    seen_at: f64,
    /// The body has been on its footprint.
    crossed: bool,
    /// Commanded and made speed summed over the cycles on it, m/s.
    commanded: f64,
    made: f64,
    caught: bool,
}

/// The navigator's experience: seen tiles waiting for the body, and the tiles labelled by it.
#[derive(Clone, Debug)]
pub struct Experience {
    config: ExperienceConfig,
    pending: VecDeque<Pending>,
    /// Kept tiles a class, oldest first.
    kept: [VecDeque<Experienced>; VegetationClass::COUNT],
    /// Bumps that labelled a tile, odom: one tile a solid.
    solids: VecDeque<Point2<Odom>>,
    /// The body's outline as sample points, robot frame.
    body: Vec<(f64, f64)>,
    /// This cycle's body points in odom, and the pending tiles the body left.
    points: Vec<Point2<Odom>>,
    done: Vec<usize>,
    /// The grass's tops by the lidar, for the tiles seen this cycle.
    tops: Tops,
    /// Experience grew since the classifier last adapted.
    changed: bool,
    adapted_at: Option<f64>,
    /// The body was against a solid last cycle: a contact is one bump however long it lasts.
    in_contact: bool,
    stats: ExperienceStats,
}

/// Counts over the experience's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExperienceStats {
    /// Tiles seen and kept pending.
    pub seen: usize,
    /// Pending tiles dropped unreached (too old, or pushed out).
    pub unreached: usize,
    /// Tiles labelled by the body, by class.
    pub labelled: [usize; VegetationClass::COUNT],
    /// Bumps that found no pending tile on their spot, or hit a solid already labelled (the
    /// cycles of a contact after its first are not bumps).
    pub bumps_unused: usize,
    /// Crossings with too little commanded speed to judge the resistance.
    pub unjudged: usize,
    /// Tiles crossed freely that the classifier called dense: sparse, or dense grass crossed
    /// at its edge, the legs cannot tell; not kept.
    pub ambiguous: usize,
    /// Crossed tiles with a solid of the lidar's or a bump on their footprint: not labelled.
    pub beside_solids: usize,
    /// Times the classifier adapted.
    pub adaptations: usize,
    /// Adaptations the classifier refused.
    pub adapt_failures: usize,
}

/// Sample points across the body: 5 along and 3 across a rectangle, the same grid clipped
/// to a circle.
fn body_points(footprint: &Footprint) -> Vec<(f64, f64)> {
    let (hl, hw) = footprint.half_extents();
    let mut out = Vec::with_capacity(15);
    for i in 0..5 {
        for j in 0..3 {
            let x = hl * (f64::from(i) / 2.0 - 1.0) * 0.9;
            let y = hw * (f64::from(j) - 1.0) * 0.9;
            let inside = match footprint {
                Footprint::Circle { radius } => x.hypot(y) <= *radius,
                _ => true,
            };
            if inside {
                out.push((x, y));
            }
        }
    }
    out
}

/// The height of the grass on a footprint's cells by the lidar's bands: the top of the mid
/// band when at least a quarter of the cells with returns reach it, else the low band's. The
/// fallback where too few of its cells hold a return below the high band to measure the tops.
fn band_height(slices: &Slices, bands: &SliceConfig, cells: &[u32]) -> f64 {
    let (low, mid) = (slices.low.data(), slices.mid.data());
    let (mut with_low, mut with_mid) = (0usize, 0usize);
    for &i in cells {
        let i = i as usize;
        let l = low.get(i).is_some_and(|&v| v > 0.0);
        let m = mid.get(i).is_some_and(|&v| v > 0.0);
        with_low += usize::from(l || m);
        with_mid += usize::from(m);
    }
    if with_mid > 0 && 4 * with_mid >= with_low {
        f64::from(bands.mid.z_max)
    } else {
        f64::from(bands.low.z_max)
    }
}

/// Cells of a footprint whose highest return must be known to measure the grass's tops.
const MIN_TOP_CELLS: usize = 8;

/// The share of a footprint's cells with returns whose highest return lies below the
/// grass's measured top: blades end at many heights, and a ray meets a blade anywhere along
/// it, so the top is an upper quantile of the cells' highest returns rather than their mean.
const TOP_QUANTILE: f64 = 0.75;

/// The highest lidar return of each grid cell, between the low band's
/// floor (below it, ground) and the high band's (above it, only trees, people and walls),
/// as the cloud showed it this cycle; 0 where none.
#[derive(Clone, Debug, Default)]
struct Tops {
    /// Per cell, row-major.
    top: Vec<f32>,
    /// Cells set this cycle, to clear before the next.
    touched: Vec<u32>,
    /// One footprint's values, for the quantile.
    values: Vec<f32>,
}

impl Tops {
    /// Fills the tops from `cloud` (robot frame, the egocentric grid's axes).
    fn fill(&mut self, cloud: &[[f32; 3]], geometry: &GridGeometry, bands: &SliceConfig) {
        for &i in &self.touched {
            if let Some(t) = self.top.get_mut(i as usize) {
                *t = 0.0;
            }
        }
        self.touched.clear();
        self.top.resize(geometry.len(), 0.0);
        let (floor, ceiling) = (bands.low.z_min, bands.high.z_min);
        for &[x, y, z] in cloud {
            // NaN fails both comparisons and is skipped.
            if !(z >= floor && z < ceiling) {
                continue;
            }
            let at = Point2::<Costmap>::new(f64::from(x), f64::from(y)).coords();
            let Some(i) = geometry.index_of(at) else {
                continue;
            };
            let Some(t) = self.top.get_mut(i) else {
                continue;
            };
            if *t == 0.0 {
                self.touched.push(i as u32);
            }
            *t = t.max(z);
        }
    }

    /// The grass's top over `cells`, m: the [`TOP_QUANTILE`] of their highest returns;
    /// `None` with fewer than [`MIN_TOP_CELLS`] cells holding one.
    fn height(&mut self, cells: &[u32]) -> Option<f64> {
        self.values.clear();
        self.values.extend(
            cells
                .iter()
                .filter_map(|&i| self.top.get(i as usize).copied())
                .filter(|&t| t > 0.0),
        );
        if self.values.len() < MIN_TOP_CELLS {
            return None;
        }
        let k = ((self.values.len() - 1) as f64 * TOP_QUANTILE).round() as usize;
        let (_, top, _) = self.values.select_nth_unstable_by(k, f32::total_cmp);
        Some(f64::from(*top))
    }
}

/// The tile whose ground footprint, seen through `to_seen` (odom into the egocentric frame
/// the tile was seen in), holds the odom point `p`.
fn tile_at(
    footprints: &TileFootprints,
    geometry: &GridGeometry,
    to_seen: &Transform2<Odom, Costmap>,
    p: Point2<Odom>,
) -> Option<usize> {
    let q = to_seen.apply(p);
    let cell: Cell = geometry.cell_of(q.coords())?;
    footprints.tile_of(cell)
}

/// A fresh classification, for [`Experience::seen`].
#[derive(Clone, Copy)]
pub(crate) struct SeenFrame<'a> {
    pub features: TileFeatures<'a>,
    /// The classifier's tiles.
    pub called: &'a [TileClassification],
    pub footprints: &'a TileFootprints,
    /// This cycle's lidar slices and their bands.
    pub slices: &'a Slices,
    pub bands: &'a SliceConfig,
    /// This cycle's cloud, robot frame, and the egocentric grid it falls on.
    pub cloud: &'a [[f32; 3]],
    pub geometry: &'a GridGeometry,
    /// Where the robot was, and when.
    pub pose: Pose2<Odom>,
    pub time: f64,
}

/// What the body did this cycle, for [`Experience::observe`].
pub(crate) struct BodyNow<'a> {
    pub pose: Pose2<Odom>,
    pub time: f64,
    pub command: Twist2,
    pub velocity: Twist2,
    pub caught: bool,
    /// The body is against a solid this cycle.
    pub collided: bool,
    /// The spot of a bump this cycle.
    pub bump: Option<UnsafeSpot>,
    /// Vertical surfaces the lidar keeps, odom.
    pub trunks: &'a [UnsafeSpot],
    /// Every solid the lidar keeps and every bump remembered, odom.
    pub solids: &'a [UnsafeSpot],
    pub bumps: &'a [(UnsafeSpot, f64)],
    pub footprints: &'a TileFootprints,
}

impl Experience {
    /// An empty experience for a body of `footprint`.
    ///
    /// # Errors
    /// As [`ExperienceConfig::validate`].
    pub fn new(config: ExperienceConfig, footprint: &Footprint) -> Result<Self, NavigatorError> {
        config.validate()?;
        Ok(Self {
            config,
            pending: VecDeque::with_capacity(config.pending),
            kept: Default::default(),
            solids: VecDeque::new(),
            body: body_points(footprint),
            points: Vec::new(),
            done: Vec::new(),
            tops: Tops::default(),
            changed: false,
            adapted_at: None,
            in_contact: false,
            stats: ExperienceStats::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ExperienceConfig {
        &self.config
    }

    /// Counts over its life.
    pub fn stats(&self) -> ExperienceStats {
        self.stats
    }

    /// Seen tiles waiting for the body.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// The kept tiles, class by class in [`VegetationClass::ALL`]'s order, oldest first in
    /// each.
    pub fn tiles(&self) -> impl Iterator<Item = &Experienced> + '_ {
        self.kept.iter().flatten()
    }

    /// Kept tiles, all classes.
    pub fn len(&self) -> usize {
        self.kept.iter().map(VecDeque::len).sum()
    }

    /// `true` with no kept tile.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The kept tiles as the classifier takes them: those to classify by, and those held
    /// out.
    pub fn selection(&self) -> (Vec<ExperiencedTile<'_>>, Vec<ExperiencedTile<'_>>) {
        fn as_tile(e: &Experienced) -> ExperiencedTile<'_> {
            ExperiencedTile {
                features: &e.features,
                class: e.class,
            }
        }
        let (held, refs): (Vec<_>, Vec<_>) = self.tiles().partition(|e| e.held_out);
        (
            refs.into_iter().map(as_tile).collect(),
            held.into_iter().map(as_tile).collect(),
        )
    }

    /// Forgets every tile, pending and kept, and the counts.
    pub fn clear(&mut self) {
        self.forget_odom();
        self.kept = Default::default();
        self.changed = false;
        self.adapted_at = None;
        self.stats = ExperienceStats::default();
    }

    /// The navigator's clock restarted: the adaptation period counts from the next cycle.
    pub(crate) fn restart_clock(&mut self) {
        self.adapted_at = None;
    }

    /// Forgets what is held in odom (the pending tiles and the bumped solids); kept tiles
    /// stay.
    pub(crate) fn forget_odom(&mut self) {
        self.pending.clear();
        self.solids.clear();
        self.in_contact = false;
    }

    /// Keeps the tiles of a fresh classification pending.
    pub(crate) fn seen(&mut self, frame: &SeenFrame<'_>) {
        let SeenFrame {
            features,
            called,
            footprints,
            slices,
            bands,
            cloud,
            geometry,
            pose,
            time,
        } = *frame;
        self.tops.fill(cloud, geometry, bands);
        for tile in 0..features.len().min(footprints.tiles().len()) {
            let (Some(row), Some(c), false) = (
                features.row(tile),
                called.get(tile),
                footprints.cell_indices(tile).is_empty(),
            ) else {
                continue;
            };
            if self.pending.len() >= self.config.pending {
                self.pending.pop_front();
                self.stats.unreached += 1;
            }
            self.pending.push_back(Pending {
                features: row.to_vec(),
                tile,
                called: c.class,
                grass_height: self
                    .tops
                    .height(footprints.cell_indices(tile))
                    .unwrap_or_else(|| band_height(slices, bands, footprints.cell_indices(tile))),
                to_seen: pose.frame_to_costmap(),
                seen_at: time,
                crossed: false,
                commanded: 0.0,
                made: 0.0,
                caught: false,
            });
            self.stats.seen += 1;
        }
    }

    /// Follows the body over the pending tiles' footprints for one cycle.
    pub(crate) fn observe(&mut self, now: &BodyNow<'_>, geometry: &GridGeometry) {
        let c = self.config;
        if let Some(spot) = now.bump.filter(|_| !self.in_contact) {
            self.bumped(now, spot, geometry);
        }
        self.in_contact = now.collided;
        let to_odom = now.pose.costmap_to_frame();
        let mut points = std::mem::take(&mut self.points);
        points.clear();
        points.extend(
            self.body
                .iter()
                .map(|&(x, y)| to_odom.apply(Point2::new(x, y))),
        );
        let command = now.command.speed();
        let judged = command >= c.min_command;
        let mut done = std::mem::take(&mut self.done);
        done.clear();
        for (k, p) in self.pending.iter_mut().enumerate() {
            let on = points
                .iter()
                .filter(|&&q| tile_at(now.footprints, geometry, &p.to_seen, q) == Some(p.tile))
                .count();
            let inside = !points.is_empty() && on as f64 >= c.body_share * points.len() as f64;
            if inside {
                p.crossed = true;
                p.caught |= now.caught;
                if judged {
                    p.commanded += command;
                    p.made += now.velocity.speed().min(command);
                }
            } else if p.crossed {
                done.push(k);
            }
        }
        for &k in done.iter().rev() {
            let Some(p) = self.pending.remove(k) else {
                continue;
            };
            // Ground the body crossed beside a solid is not all pliable.
            let on_footprint = |at: Point2<Odom>| {
                tile_at(now.footprints, geometry, &p.to_seen, at) == Some(p.tile)
            };
            let solid = now.solids.iter().any(|s| on_footprint(s.at))
                || now.bumps.iter().any(|(s, _)| on_footprint(s.at));
            if solid {
                self.stats.beside_solids += 1;
            } else {
                self.crossed(p, now.time);
            }
        }
        let before = self.pending.len();
        self.pending
            .retain(|p| p.crossed || now.time - p.seen_at <= c.pending_for);
        self.stats.unreached += before - self.pending.len();
        // Kept for the next cycle's use: the control cycle does not allocate them again.
        self.points = points;
        self.done = done;
    }

    /// A pending tile the body crossed and left.
    fn crossed(&mut self, p: Pending, time: f64) {
        let evidence = if p.caught {
            Evidence::Caught
        } else if p.commanded <= 0.0 {
            self.stats.unjudged += 1;
            return;
        } else if 1.0 - p.made / p.commanded > self.config.drag_above * p.grass_height {
            Evidence::Slowed
        } else {
            Evidence::Free
        };
        let class = match evidence {
            Evidence::Free if p.called == VegetationClass::DenseGrass => {
                self.stats.ambiguous += 1;
                return;
            }
            Evidence::Free => VegetationClass::SparseGrass,
            _ => VegetationClass::DenseGrass,
        };
        self.keep(p, class, evidence, time);
    }

    /// A bump at `spot`: the newest pending tile that shows its ground becomes a solid, once
    /// a solid.
    fn bumped(&mut self, now: &BodyNow<'_>, spot: UnsafeSpot, geometry: &GridGeometry) {
        let same = self
            .solids
            .iter()
            .any(|s| s.distance(spot.at) < self.config.same_solid);
        let newest = self
            .pending
            .iter()
            .rposition(|p| tile_at(now.footprints, geometry, &p.to_seen, spot.at) == Some(p.tile));
        let (false, Some(k)) = (same, newest) else {
            self.stats.bumps_unused += 1;
            return;
        };
        let Some(p) = self.pending.remove(k) else {
            return;
        };
        if self.solids.len() >= self.config.pending {
            self.solids.pop_front();
        }
        self.solids.push_back(spot.at);
        let tree = now
            .trunks
            .iter()
            .any(|t| t.at.distance(spot.at) <= self.config.trunk_radius + t.radius);
        let class = if tree {
            VegetationClass::Tree
        } else {
            VegetationClass::Bush
        };
        self.keep(p, class, Evidence::Bump, now.time);
    }

    fn keep(&mut self, p: Pending, class: VegetationClass, evidence: Evidence, time: f64) {
        let i = class.index();
        // The count of tiles ever labelled this class decides which are held out.
        let n = self.stats.labelled[i];
        self.stats.labelled[i] += 1;
        let held_out = n % self.config.held_out_every == self.config.held_out_every - 1;
        let kept = &mut self.kept[i];
        // At most `per_class` to classify by and as many held out: the oldest of its kind out.
        let same_kind = kept.iter().filter(|e| e.held_out == held_out).count();
        if same_kind >= self.config.per_class
            && let Some(oldest) = kept.iter().position(|e| e.held_out == held_out)
        {
            kept.remove(oldest);
        }
        kept.push_back(Experienced {
            features: p.features,
            class,
            evidence,
            seen_at: p.seen_at,
            tile: p.tile,
            time,
            held_out,
        });
        self.changed = true;
    }

    /// The classifier should adapt at the next chance (a new classifier).
    pub(crate) fn mark_changed(&mut self) {
        self.changed = !self.is_empty();
    }

    /// Whether the classifier should adapt now: experience grew and the period passed.
    pub(crate) fn due(&self, time: f64) -> bool {
        self.config.adapt
            && self.changed
            && self
                .adapted_at
                .is_none_or(|t| time - t >= self.config.adapt_period)
    }

    /// The classifier adapted (or refused to) at `time`.
    pub(crate) fn mark_adapted(&mut self, time: f64, ok: bool) {
        self.changed = false;
        self.adapted_at = Some(time);
        if ok {
            self.stats.adaptations += 1;
        } else {
            self.stats.adapt_failures += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 m x 2 m grid at 10 cm, centred on the robot.
    fn geometry() -> GridGeometry {
        GridGeometry::centered(20, 20, 0.1).unwrap()
    }

    #[test]
    fn the_grass_top_is_an_upper_quantile_of_the_cells_highest_returns() {
        let g = geometry();
        let bands = SliceConfig::default();
        // Ten cells along x, each with a low blade return and its highest at 0.6 + 0.1 k m.
        let mut cloud = Vec::new();
        for k in 0..10 {
            let x = -0.95 + 0.1 * k as f32;
            cloud.push([x, 0.05, 0.2]);
            cloud.push([x, 0.05, 0.6 + 0.1 * k as f32]);
        }
        // Ground, a tree's crown above the high band's floor and a NaN point are not grass.
        cloud.push([-0.95, 0.05, 0.01]);
        cloud.push([-0.85, 0.05, 2.5]);
        cloud.push([f32::NAN, 0.05, 1.0]);
        let mut tops = Tops::default();
        tops.fill(&cloud, &g, &bands);
        let cells: Vec<u32> = (0..10)
            .map(|k| {
                let at = Point2::<Costmap>::new(-0.95 + 0.1 * k as f64, 0.05).coords();
                g.index_of(at).unwrap() as u32
            })
            .collect();
        // The 0.75 quantile of 0.6 .. 1.5 m: the seventh of ten (index round(9 * 0.75) = 7).
        let h = tops.height(&cells).unwrap();
        assert!((h - 1.3).abs() < 1e-6, "{h}");
        // Too few cells with a return to measure a top.
        assert_eq!(tops.height(&cells[..MIN_TOP_CELLS - 1]), None);
        // The next cloud starts from nothing: an empty one leaves no top.
        tops.fill(&[], &g, &bands);
        assert_eq!(tops.height(&cells), None);
    }
}
