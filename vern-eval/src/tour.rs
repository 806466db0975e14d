//! A tour: one navigator walks worlds one after another, its memories of odom reset between
//! worlds and its experience kept, so that its classifier can adapt to a field it was not
//! trained on ([`NavigatorConfig::experience`](vern_nav::NavigatorConfig::experience)).
//! [`run_tour`] walks one [`TourMode`]; [`blocks`] sums the worlds in blocks;
//! [`tour_plot`] draws the classifier's accuracy per block, a line a mode.

use image::{Rgb, RgbImage};
use vern_classify::report::{draw_text, fill, text_width};
use vern_classify::{Metrics, VegetationClassifier};
use vern_core::VegetationClass;
use vern_nav::{ExperienceConfig, ExperienceStats, Navigator};
use vern_sim::Season;

use crate::eval::{
    EvalConfig, EvalError, Method, Outcome, PaperOutcome, Target, TrialResult, WorldFamily,
    navigator_config_for, run_trial_with, wilson,
};

/// How a tour's navigator sees and learns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TourMode {
    /// The worlds in the season the classifier was trained in, without adaptation: the
    /// accuracy to reach.
    Trained,
    /// The tour's season, without adaptation.
    Off,
    /// The tour's season, the classifier adapting to the experience.
    On,
}

impl TourMode {
    /// Every mode.
    pub const ALL: [TourMode; 3] = [TourMode::Trained, TourMode::Off, TourMode::On];

    /// Its id on the command line and in the records.
    pub const fn id(self) -> &'static str {
        match self {
            TourMode::Trained => "trained",
            TourMode::Off => "off",
            TourMode::On => "on",
        }
    }

    /// The mode of `id`.
    pub fn parse(id: &str) -> Option<TourMode> {
        Self::ALL.into_iter().find(|m| m.id() == id)
    }

    /// Its name in tables and legends.
    pub const fn label(self) -> &'static str {
        match self {
            TourMode::Trained => "season trained in, not adapting",
            TourMode::Off => "new season, not adapting",
            TourMode::On => "new season, adapting",
        }
    }

    const fn color(self) -> [u8; 3] {
        match self {
            TourMode::Trained => [120, 120, 120],
            TourMode::Off => [200, 60, 40],
            TourMode::On => [30, 110, 200],
        }
    }
}

impl std::str::FromStr for TourMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s).ok_or_else(|| format!("{s:?} is no tour mode (trained, off, on)"))
    }
}

/// How a tour runs.
#[derive(Clone, Debug, PartialEq)]
pub struct TourConfig {
    /// The family of the worlds (default mixed).
    pub family: WorldFamily,
    /// The trials' clock, tiles and first world's seed (`seed`; `trials` worlds are walked,
    /// worlds `seed`, `seed + 1`, ...); its season is ignored.
    pub eval: EvalConfig,
    /// The season the classifier was trained in (default summer).
    pub trained: Season,
    /// The tour's season (default autumn).
    pub season: Season,
    /// How the navigator learns in [`TourMode::On`].
    pub experience: ExperienceConfig,
}

impl Default for TourConfig {
    fn default() -> Self {
        Self {
            family: WorldFamily::Mixed,
            eval: EvalConfig {
                trials: 30,
                ..EvalConfig::default()
            },
            trained: Season::Summer,
            season: Season::Autumn,
            experience: ExperienceConfig::default(),
        }
    }
}

/// One world of a tour.
#[derive(Clone, Debug)]
pub struct TourWorld {
    /// The mode it was walked in.
    pub mode: TourMode,
    /// Its place in the tour, from 0.
    pub index: usize,
    /// The trial.
    pub result: TrialResult,
    /// The experience's counts after it (none without adaptation).
    pub experience: Option<ExperienceStats>,
    /// Experienced tiles kept after it, by class.
    pub kept: [usize; VegetationClass::COUNT],
    /// The tiles the legs labelled in this world: rows the true class (by the evaluation's
    /// label rule), columns the legs' class.
    pub legs: [[usize; VegetationClass::COUNT]; VegetationClass::COUNT],
    /// Tiles the legs labelled in this world that the label rule gives no class.
    pub legs_unscored: usize,
}

impl TourWorld {
    /// Its record in `tour.jsonl`: the mode, the index, the trial's record
    /// ([`TrialResult::to_json`]), the experience's counts, the kept tiles and the legs'
    /// labels against the truth.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "mode": self.mode.id(),
            "index": self.index,
            "trial": self.result.to_json(),
            "experience": self.experience.map(|s| serde_json::json!({
                "seen": s.seen,
                "unreached": s.unreached,
                "labelled": s.labelled,
                "bumps_unused": s.bumps_unused,
                "unjudged": s.unjudged,
                "ambiguous": s.ambiguous,
                "beside_solids": s.beside_solids,
                "adaptations": s.adaptations,
                "adapt_failures": s.adapt_failures,
            })),
            "kept": self.kept,
            "legs_confusion": self.legs,
            "legs_unscored": self.legs_unscored,
        })
    }
}

/// `[usize; 4]` of a JSON array.
fn four(v: Option<&serde_json::Value>) -> Option<[usize; VegetationClass::COUNT]> {
    let a = v?.as_array()?;
    let mut out = [0; VegetationClass::COUNT];
    if a.len() != out.len() {
        return None;
    }
    for (o, x) in out.iter_mut().zip(a) {
        *o = usize::try_from(x.as_u64()?).ok()?;
    }
    Some(out)
}

impl TourWorld {
    /// Reads a record of [`TourWorld::to_json`] back.
    ///
    /// # Errors
    /// [`EvalError::Record`] naming the first field that is missing or of the wrong kind.
    pub fn from_json(v: &serde_json::Value) -> Result<TourWorld, EvalError> {
        let bad = EvalError::Record;
        let mode = v
            .get("mode")
            .and_then(|m| m.as_str())
            .and_then(TourMode::parse)
            .ok_or(bad("mode"))?;
        let uint = |x: Option<&serde_json::Value>, k| {
            x.and_then(serde_json::Value::as_u64)
                .and_then(|n| usize::try_from(n).ok())
                .ok_or(bad(k))
        };
        let index = uint(v.get("index"), "index")?;
        let result = TrialResult::from_json(v.get("trial").ok_or(bad("trial"))?)?;
        let experience = match v.get("experience") {
            None | Some(serde_json::Value::Null) => None,
            Some(e) => Some(ExperienceStats {
                seen: uint(e.get("seen"), "experience.seen")?,
                unreached: uint(e.get("unreached"), "experience.unreached")?,
                labelled: four(e.get("labelled")).ok_or(bad("experience.labelled"))?,
                bumps_unused: uint(e.get("bumps_unused"), "experience.bumps_unused")?,
                unjudged: uint(e.get("unjudged"), "experience.unjudged")?,
                ambiguous: uint(e.get("ambiguous"), "experience.ambiguous")?,
                beside_solids: uint(e.get("beside_solids"), "experience.beside_solids")?,
                adaptations: uint(e.get("adaptations"), "experience.adaptations")?,
                adapt_failures: uint(e.get("adapt_failures"), "experience.adapt_failures")?,
            }),
        };
        let kept = four(v.get("kept")).ok_or(bad("kept"))?;
        let rows = v
            .get("legs_confusion")
            .and_then(|r| r.as_array())
            .filter(|r| r.len() == VegetationClass::COUNT)
            .ok_or(bad("legs_confusion"))?;
        let mut legs = [[0; VegetationClass::COUNT]; VegetationClass::COUNT];
        for (l, r) in legs.iter_mut().zip(rows) {
            *l = four(Some(r)).ok_or(bad("legs_confusion"))?;
        }
        Ok(TourWorld {
            mode,
            index,
            result,
            experience,
            kept,
            legs,
            legs_unscored: uint(v.get("legs_unscored"), "legs_unscored")?,
        })
    }
}

/// The navigator of `mode`: VERN-rs's default, with the experience in [`TourMode::On`].
///
/// # Errors
/// The navigator's configuration errors.
pub fn tour_navigator(
    mode: TourMode,
    cfg: &TourConfig,
    classifier: &VegetationClassifier,
) -> Result<Navigator, EvalError> {
    let mut config = navigator_config_for(Method::Vern, &cfg.eval);
    config.experience = (mode == TourMode::On).then_some(cfg.experience);
    Ok(Navigator::standard(config)?.with_classifier(Box::new(classifier.clone())))
}

/// Walks the tour of `mode`: the worlds in order, one navigator, calling `done` after each
/// world. Returns the worlds and the navigator as the tour left it.
///
/// # Errors
/// As [`run_trial_with`].
pub fn run_tour(
    mode: TourMode,
    cfg: &TourConfig,
    classifier: &VegetationClassifier,
    done: &mut dyn FnMut(&TourWorld),
) -> Result<(Vec<TourWorld>, Navigator), EvalError> {
    let mut nav = tour_navigator(mode, cfg, classifier)?;
    let eval = EvalConfig {
        season: Some(match mode {
            TourMode::Trained => cfg.trained,
            _ => cfg.season,
        }),
        ..cfg.eval
    };
    let target = Target::Family(cfg.family);
    let mut worlds = Vec::with_capacity(eval.trials);
    for index in 0..eval.trials {
        // The true class of each tile of each frame, by the frame's time.
        let mut truth: Vec<(f64, Vec<Option<VegetationClass>>)> = Vec::new();
        let mut legs = [[0; VegetationClass::COUNT]; VegetationClass::COUNT];
        let mut unscored = 0;
        let mut labelled = nav.experience().map(|e| e.stats().labelled);
        let result = run_trial_with(&target, Method::Vern, index, &eval, &mut nav, &mut |c| {
            if !c.truth.is_empty() {
                truth.push((
                    c.time,
                    c.truth.iter().map(|t| t.label(&eval.label)).collect(),
                ));
            }
            let (Some(e), Some(before)) = (c.navigator.experience(), labelled.as_mut()) else {
                return;
            };
            let now = e.stats().labelled;
            for class in VegetationClass::ALL {
                let new = now[class.index()] - before[class.index()];
                if new == 0 {
                    continue;
                }
                let of_class: Vec<_> = e.tiles().filter(|t| t.class == class).collect();
                for t in &of_class[of_class.len().saturating_sub(new)..] {
                    let label = truth
                        .iter()
                        .rev()
                        .find(|(at, _)| *at == t.seen_at)
                        .and_then(|(_, l)| l.get(t.tile).copied().flatten());
                    match label {
                        Some(l) => legs[l.index()][class.index()] += 1,
                        None => unscored += 1,
                    }
                }
            }
            *before = now;
        })?;
        let mut kept = [0; VegetationClass::COUNT];
        if let Some(e) = nav.experience() {
            for t in e.tiles() {
                kept[t.class.index()] += 1;
            }
        }
        let world = TourWorld {
            mode,
            index,
            result,
            experience: nav.experience().map(|e| e.stats()),
            kept,
            legs,
            legs_unscored: unscored,
        };
        done(&world);
        worlds.push(world);
    }
    Ok((worlds, nav))
}

/// A block of a tour's worlds, summed.
#[derive(Clone, Debug, PartialEq)]
pub struct TourBlock {
    /// The mode.
    pub mode: TourMode,
    /// The first and last world's index.
    pub worlds: (usize, usize),
    /// The classifier on the block's tiles (the evaluation's label rule).
    pub metrics: Metrics,
    /// Trials that reached the goal (ours: bumps allowed).
    pub success: usize,
    /// Trials that reached the goal without touching a solid (the paper's rule).
    pub paper_success: usize,
    /// Trials that ended frozen by the paper's rule.
    pub paper_freezing: usize,
    /// Trials with a freeze of 5 s anywhere (ours).
    pub froze: usize,
    /// Trials.
    pub trials: usize,
    /// The legs' labels against the truth over the block.
    pub legs: [[usize; VegetationClass::COUNT]; VegetationClass::COUNT],
}

impl TourBlock {
    /// The share of the legs' labels that the label rule agrees with, `None` without one.
    pub fn legs_accuracy(&self) -> Option<f64> {
        let n: usize = self.legs.iter().flatten().sum();
        let right: usize = (0..VegetationClass::COUNT).map(|i| self.legs[i][i]).sum();
        (n > 0).then(|| right as f64 / n as f64)
    }

    /// Its record in `tour.json`, with 95 % Wilson intervals of the rates.
    pub fn to_json(&self) -> serde_json::Value {
        let rate = |k: usize| {
            let (lo, hi) = wilson(k, self.trials);
            serde_json::json!({ "k": k, "n": self.trials, "ci95": [lo, hi] })
        };
        serde_json::json!({
            "mode": self.mode.id(),
            "worlds": [self.worlds.0, self.worlds.1],
            "accuracy": self.metrics.accuracy,
            "macro_f1": self.metrics.macro_f1,
            "confusion": self.metrics.confusion,
            "success": rate(self.success),
            "paper_success": rate(self.paper_success),
            "paper_freezing": rate(self.paper_freezing),
            "froze": rate(self.froze),
            "legs_confusion": self.legs,
            "legs_accuracy": self.legs_accuracy(),
        })
    }
}

/// The worlds of one mode in blocks of `size` (the last may be shorter); none for a size
/// of 0.
pub fn blocks(worlds: &[TourWorld], size: usize) -> Vec<TourBlock> {
    if size == 0 {
        return Vec::new();
    }
    worlds
        .chunks(size)
        .map(|part| {
            let mut confusion = [[0; VegetationClass::COUNT]; VegetationClass::COUNT];
            let mut legs = [[0; VegetationClass::COUNT]; VegetationClass::COUNT];
            for w in part {
                for i in 0..VegetationClass::COUNT {
                    for j in 0..VegetationClass::COUNT {
                        confusion[i][j] += w.result.confusion[i][j];
                        legs[i][j] += w.legs[i][j];
                    }
                }
            }
            let count =
                |f: &dyn Fn(&TrialResult) -> bool| part.iter().filter(|w| f(&w.result)).count();
            TourBlock {
                mode: part[0].mode,
                worlds: (part[0].index, part[part.len() - 1].index),
                metrics: Metrics::from_confusion(confusion),
                success: count(&|r| r.outcome == Outcome::Reached),
                paper_success: count(&|r| r.paper_outcome() == PaperOutcome::Success),
                paper_freezing: count(&|r| r.paper_outcome() == PaperOutcome::Freezing),
                froze: count(&|r| r.froze),
                trials: part.len(),
                legs,
            }
        })
        .collect()
}

const INK: [u8; 3] = [25, 25, 25];
const GRID: [u8; 3] = [225, 225, 225];

/// Draws a line of width 3 from `a` to `b`.
fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        fill(
            img,
            (x - 1.0).max(0.0) as u32,
            (y - 1.0).max(0.0) as u32,
            3,
            3,
            c,
        );
    }
}

/// The classifier's accuracy per block, a line and its dots a mode, with axes, a title and
/// a legend; `blocks` of several modes, each mode's in order.
pub fn tour_plot(blocks: &[TourBlock], title: &str) -> RgbImage {
    let legend_w = TourMode::ALL
        .iter()
        .map(|m| text_width(m.label(), 2))
        .max()
        .unwrap_or(0);
    let (left, top, right, bottom) = (60.0, 56.0, 380.0, 356.0);
    let w = (right as u32 + 52 + legend_w + 12).max(text_width(title, 2) + 16);
    let h = 416u32;
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    draw_text(&mut img, 8, 8, title, 2, INK, None);
    let n = blocks
        .iter()
        .map(|b| b.worlds.1 + 1)
        .max()
        .unwrap_or(1)
        .max(1);
    let per = blocks
        .first()
        .map_or(1, |b| b.worlds.1 - b.worlds.0 + 1)
        .max(1);
    let count = n.div_ceil(per).max(1);
    let x_of = |i: usize| left + (right - left) * (i as f64 + 0.5) / count as f64;
    let y_of = |v: f64| bottom - (bottom - top) * v.clamp(0.0, 1.0);
    for k in 0..=10 {
        let y = y_of(k as f64 / 10.0);
        fill(
            &mut img,
            left as u32,
            y as u32,
            (right - left) as u32,
            1,
            GRID,
        );
        if k % 2 == 0 {
            draw_text(
                &mut img,
                18,
                y as u32 - 6,
                &format!("{:.1}", k as f64 / 10.0),
                2,
                INK,
                None,
            );
        }
    }
    fill(
        &mut img,
        left as u32,
        top as u32,
        2,
        (bottom - top) as u32,
        INK,
    );
    fill(
        &mut img,
        left as u32,
        bottom as u32,
        (right - left) as u32,
        2,
        INK,
    );
    for i in 0..count {
        let label = format!("{}-{}", i * per + 1, ((i + 1) * per).min(n));
        let x = x_of(i) as u32;
        draw_text(
            &mut img,
            x.saturating_sub(text_width(&label, 2) / 2),
            bottom as u32 + 8,
            &label,
            2,
            INK,
            None,
        );
    }
    draw_text(
        &mut img,
        left as u32,
        bottom as u32 + 30,
        "worlds of the tour, in blocks",
        2,
        INK,
        None,
    );
    draw_text(&mut img, 8, 30, "closed-loop accuracy", 2, INK, None);
    let mut legend_y = top as u32;
    for mode in TourMode::ALL {
        let of: Vec<&TourBlock> = blocks.iter().filter(|b| b.mode == mode).collect();
        if of.is_empty() {
            continue;
        }
        let points: Vec<(f64, f64)> = of
            .iter()
            .map(|b| (x_of(b.worlds.0 / per), y_of(b.metrics.accuracy)))
            .collect();
        for p in points.windows(2) {
            line(&mut img, p[0], p[1], mode.color());
        }
        for &(x, y) in &points {
            fill(&mut img, x as u32 - 4, y as u32 - 4, 9, 9, mode.color());
        }
        fill(
            &mut img,
            right as u32 + 20,
            legend_y + 5,
            26,
            4,
            mode.color(),
        );
        draw_text(
            &mut img,
            right as u32 + 52,
            legend_y,
            mode.label(),
            2,
            INK,
            None,
        );
        legend_y += 20;
    }
    img
}
