//! Replays one trial of `evaluate` and shows what the navigator saw: a line per cycle (time,
//! pose, status, the obstacle cells of `C_VA` cleared by a tile now / by the class memory /
//! never classified, the tiles' classes and confidences against their true classes) and, every
//! `--every` cycles, the cost map `C_VA` with the guide path (orange), the planner's rollout
//! (blue), the tiles' outlines, the hidden ground's outline (cyan), the low solids'
//! (red-orange) and the doubted cells' (yellow: classed bush or tree, but taller than a bush
//! and without a detector's surface), and on top the closed cells (magenta: unsafe spots and remembered solid
//! surfaces), each with a legend and a 1 m scale bar, the camera image, and the camera image
//! with the tiles as the ROS node draws them on `/vern/tiles/image` (`tiles_*.png`, and beside
//! the cost map in `view_*.png`); at the end,
//! `trial.png`: the world from above with the path, the recovery's stretches, where each
//! freeze began, the bumps and the collision.
//!
//! ```sh
//! cargo run --release -p vern-eval --example trial -- --scenario 2 --trial 0 --method vern --every 10
//! ```
//!
//! Flags: `--scenario N` [2], `--family paper|mixed|occluded` (world S + K) or `--world FILE`,
//! `--trial K` [0], `--seed S` [1], `--method ID`
//! [vern], `--weights DIR` [`weights/vern-small`], `--every N` [10] (0: no pictures),
//! `--out DIR` [`out/trial`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::VegetationClassifier;
use vern_costmap::{ColorScale, Picture};
use vern_eval::cli;
use vern_eval::eval::{EvalConfig, TrialCycle, run_trial_observed, trial_figure};
use vern_eval::figure::{LegendEntry, Swatch, framed, side_by_side};

#[path = "shared/trial_args.rs"]
mod trial_args;
use trial_args::TrialArgs;

/// Replays one trial of evaluate, a line per cycle and the cost map every few cycles.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    pick: TrialArgs,
    /// Draw the cost map every this many cycles (0: no pictures).
    #[arg(long, value_name = "N", default_value_t = 10)]
    every: usize,
    /// Where the pictures go.
    #[arg(long, value_name = "DIR", default_value = "out/trial")]
    out: PathBuf,
}

const GUIDE: [u8; 3] = [240, 150, 0];
const ROLLOUT: [u8; 3] = [30, 60, 240];
const TILES: [u8; 3] = [40, 40, 200];
const HIDDEN: [u8; 3] = [0, 190, 200];
const LOW_SOLIDS: [u8; 3] = [255, 90, 20];
const DOUBTED: [u8; 3] = [230, 200, 0];
const CLOSED: [u8; 3] = [200, 0, 200];

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = EvalConfig {
        seed: args.pick.seed,
        ..EvalConfig::default()
    };
    let target = args.pick.target()?;
    let weights = args.pick.weights();
    let (trial, method, every, out) = (args.pick.trial, args.pick.method, args.every, args.out);
    std::fs::create_dir_all(&out)?;
    let classifier = if method.uses_classifier() {
        Some(VegetationClassifier::load(
            &weights,
            &args.pick.device.open()?,
        )?)
    } else {
        None
    };
    let scale = ColorScale::default();
    let seed = target.trial_seed(cfg.seed, trial);
    let title = format!(
        "{} on {}, trial {trial}, world seed {seed}",
        method.id(),
        target.name()
    );
    let mut legend: Vec<LegendEntry> = scale
        .legend()
        .into_iter()
        .map(|(label, c)| LegendEntry::new(label, Swatch::Fill(c)))
        .collect();
    legend.extend([
        LegendEntry::new("guide path", Swatch::Dot(GUIDE)),
        LegendEntry::new("planner's rollout", Swatch::Dot(ROLLOUT)),
        LegendEntry::new("camera tiles", Swatch::Outline(TILES)),
        LegendEntry::new("hidden ground", Swatch::Outline(HIDDEN)),
        LegendEntry::new("low solids", Swatch::Outline(LOW_SOLIDS)),
        LegendEntry::new("doubted cells", Swatch::Outline(DOUBTED)),
        LegendEntry::new("closed cells", Swatch::Dot(CLOSED)),
    ]);
    // The tiles image: each tile outlined in its class's colour, its confidence the length of
    // the bar along its top.
    let mut tiles_legend: Vec<LegendEntry> = vern_nav::vern_core::VegetationClass::ALL
        .iter()
        .map(|&k| LegendEntry::new(k.name(), Swatch::Outline(vern_ros2::viz::class_color(k))))
        .collect();
    tiles_legend.push(LegendEntry::new(
        "bar: confidence",
        Swatch::Fill([120, 120, 120]),
    ));
    let mut cycle = 0usize;
    let mut failure: Option<String> = None;
    let mut observe = |c: &TrialCycle<'_>| {
        let nav = c.navigator;
        let tiles: Vec<String> = nav
            .tiles()
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let truth = c
                    .truth
                    .get(i)
                    .map(|t| t.class().map_or("-", |c| c.name()))
                    .unwrap_or("");
                format!("{}:{:.2}/{}", t.class.name(), t.kappa, truth)
            })
            .collect();
        println!(
            "t {:5.1} pose ({:6.2}, {:6.2}, {:5.2}) {:?}{} cmd ({:.3}, {:.3}, {:.3}) path {} \
             cells {} {}",
            c.time,
            c.pose.x,
            c.pose.y,
            c.pose.yaw,
            c.output.status,
            match (c.output.status, nav.recovery()) {
                (vern_nav::Status::Recovering(_), Some(r)) => format!(" [{}]", r.name()),
                _ => String::new(),
            },
            c.output.command.vx,
            c.output.command.vy,
            c.output.command.wz,
            nav.guide_path().len(),
            {
                let s = nav.vegetation().stats();
                format!("{}/{}/{}", s.classified_now, s.from_memory, s.unclassified)
            },
            if c.output.classified {
                tiles.join(" ")
            } else {
                String::new()
            }
        );
        if every > 0 && cycle.is_multiple_of(every) {
            let mut pic = Picture::from_layer(nav.costmap(), 100.0, &scale, 3);
            for p in nav.guide_path() {
                pic.mark(nalgebra::Point2::new(p.x, p.y), 0.03, GUIDE);
            }
            for p in nav.planner().rollout() {
                pic.mark(nalgebra::Point2::new(p.x, p.y), 0.04, ROLLOUT);
            }
            for t in 0..nav.vegetation().footprints().tiles().len() {
                pic.outline(nav.vegetation().footprints().cell_indices(t), TILES);
            }
            // What the occlusion layer slows the robot near: grass no sensor saw below, low
            // solids whose flanks the lidar cannot see, and cells it doubts are solid.
            if let Some(h) = nav.hidden_ground() {
                pic.outline(h.cells(), HIDDEN);
                pic.outline(h.low_solids(), LOW_SOLIDS);
                pic.outline(h.doubted(), DOUBTED);
            }
            // Closed cells (unsafe spots, remembered solid surfaces) on top, where outlines hide them.
            let map = nav.costmap();
            let g = map.geometry();
            for (i, v) in map.data().iter().enumerate() {
                if v.is_infinite()
                    && let Some(c) = g.cell(i).and_then(|c| g.cell_center(c))
                {
                    pic.mark(c, 0.02, CLOSED);
                }
            }
            let name = out.join(format!("costmap_{cycle:04}.png"));
            let heading = format!(
                "{title}\nC_VA at t {:.1} s, odom frame, {:?}",
                c.time, c.output.status
            );
            let figure = framed(pic.image(), &heading, pic.px_per_m(), &legend);
            if let Err(e) = figure.save(&name) {
                failure.get_or_insert(format!("{}: {e}", name.display()));
            }
            if let Some(img) = c.image {
                let name = out.join(format!("camera_{cycle:04}.png"));
                if let Err(e) = img.save_png(&name) {
                    failure.get_or_insert(format!("{}: {e}", name.display()));
                }
                // What the ROS node publishes on /vern/tiles/image, by its own builder, beside
                // the cost map: the pair RViz shows with rviz/vern.rviz.
                let frame = vern_ros2::convert::RgbFrame {
                    width: img.width,
                    height: img.height,
                    data: img.rgb.to_vec(),
                };
                let stamp = vern_ros2::msg::Time::default();
                if let Some(msg) = vern_ros2::viz::tiles_image(nav, &frame, "camera", stamp)
                    && let Some(rgb) = image::RgbImage::from_raw(msg.width, msg.height, msg.data)
                {
                    let heading = format!(
                        "the tiles as vern-ros2 draws them\n(/vern/tiles/image), t {:.1} s",
                        c.time
                    );
                    let tiles = framed(&rgb, &heading, f64::NAN, &tiles_legend);
                    let view = side_by_side(&[figure.clone(), tiles.clone()], 16);
                    for (kind, pic) in [("tiles", &tiles), ("view", &view)] {
                        let name = out.join(format!("{kind}_{cycle:04}.png"));
                        if let Err(e) = pic.save(&name) {
                            failure.get_or_insert(format!("{}: {e}", name.display()));
                        }
                    }
                }
            }
        }
        cycle += 1;
    };
    let r = run_trial_observed(
        &target,
        method,
        trial,
        &cfg,
        classifier.as_ref(),
        &mut observe,
    )?;
    if let Some(f) = failure {
        return Err(f.into());
    }
    let name = out.join("trial.png");
    trial_figure(&target.world(cfg.seed, trial), &title, &[&r], cfg.dt)
        .save(&name)
        .map_err(|e| format!("{}: {e}", name.display()))?;
    println!(
        "{} on {} trial {}: {} at {:.1} s{}, path {:.2} m (straight {:.2} m), {} recoveries, {} entrapments, \
         {} of {} non-pliable tiles called grass",
        method.id(),
        r.target,
        trial,
        r.outcome.name(),
        r.time,
        r.froze_at
            .map_or(String::new(), |t| format!(", froze from {t:.1} s")),
        r.path_length,
        r.straight,
        r.recoveries,
        r.entrapments,
        r.npv_as_pv,
        r.npv_tiles
    );
    Ok(())
}
