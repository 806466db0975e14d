//! The simulator's four scenarios, seen from above, from the robot's camera and by its lidar,
//! and walked by a robot that heads straight for the goal with no perception at all: what
//! the navigator is up against.
//!
//! For each scenario it writes `scenario_N.png` (the world from above; the lidar's returns
//! from the start, coloured by what they hit; the straight-line walk in blue, a cross where it
//! collided), `camera_N_raw.png` (the camera's view from the start, as a classifier gets it)
//! and `camera_N.png` (the same with its 2 x 2 tiles and
//! their true classes, green for grass, red for bush or tree, grey for bare ground), and
//! `overview.png`, the four top views with their camera views below, `seasons.png`, each
//! scenario's camera view in every season (a row a season); and prints one line a
//! scenario: how the walk ended, how long it took,
//! how often dense grass caught the robot, and how many lidar returns came from grass.
//!
//! ```text
//! cargo run --release -p vern-eval --example sim_scenarios [-- --seed S --out DIR --season autumn]
//! ```

use std::path::PathBuf;

use std::process::ExitCode;

use clap::Parser;
use image::{Rgb, RgbImage};
use vern_core::{TileGrid, Twist2, VegetationClass};
use vern_sim::{
    Camera, CameraConfig, Lidar, LidarConfig, Light, Robot, RobotConfig, Scenario, SimRng, Surface,
    TopView, Track,
};

const DT: f64 = 0.05;

/// The simulator's four scenarios from above, from the camera and by the lidar, each walked
/// straight at the goal with no perception.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The seed the scenarios are generated from.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Where the pictures go.
    #[arg(long, value_name = "DIR", default_value = "out/sim_scenarios")]
    out: PathBuf,
    /// The season the worlds are seen in (summer, autumn): colours only, the shapes and the
    /// walks are the same.
    #[arg(long, value_name = "SEASON", default_value = "summer")]
    season: vern_sim::Season,
}

fn main() -> ExitCode {
    vern_eval::cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let (seed, out) = (args.seed, args.out);
    std::fs::create_dir_all(&out)?;
    let mut lidar = Lidar::new(LidarConfig::default())?;
    let mut camera = Camera::new(CameraConfig::default().resized(320, 240))?;
    let mut panels = Vec::new();
    // The camera's view from the start in every season, a column a scenario.
    let mut seasons: Vec<Vec<RgbImage>> = Vec::new();
    for scenario in Scenario::ALL {
        let n = scenario.number();
        let mut world = scenario.generate(seed);
        world.season = args.season;
        let mut rng = SimRng::stream(seed, n as u64);

        // The lidar from the start, in the world frame.
        let scan = lidar.scan(&world, world.start, &mut rng);
        let (s, c) = world.start.yaw.sin_cos();
        let mut by_kind: Vec<(Surface, Vec<[f64; 2]>)> = Vec::new();
        for (p, su) in scan.points.iter().zip(&scan.surfaces) {
            if p[0].is_nan() || p[2] < 0.05 {
                continue;
            }
            let (x, y) = (p[0] as f64, p[1] as f64);
            let w = [world.start.x + c * x - s * y, world.start.y + s * x + c * y];
            match by_kind.iter_mut().find(|(k, _)| k == su) {
                Some((_, v)) => v.push(w),
                None => by_kind.push((*su, vec![w])),
            }
        }
        let grass_returns: usize = by_kind
            .iter()
            .filter(|(k, _)| matches!(k, Surface::SparseGrass | Surface::DenseGrass))
            .map(|(_, v)| v.len())
            .sum();

        // Straight for the goal, holonomic, for at most 60 s.
        let mut robot = Robot::new(RobotConfig::default(), world.start, seed)?;
        let mut path = vec![[world.start.x, world.start.y]];
        let mut ending = "timed out after 60 s";
        let mut collision = None;
        let mut t = 0.0;
        while t < 60.0 {
            let p = robot.pose();
            let (dx, dy) = (world.goal.x - p.x, world.goal.y - p.y);
            if dx.hypot(dy) < 0.5 {
                ending = "reached the goal";
                break;
            }
            let (s, c) = p.yaw.sin_cos();
            let k = 0.8 / dx.hypot(dy).max(0.8);
            let cmd = Twist2::new((c * dx + s * dy) * k, (-s * dx + c * dy) * k, 0.0);
            let report = robot.step(&world, cmd, DT)?;
            t += DT;
            path.push([report.pose.x, report.pose.y]);
            if let Some(hit) = report.collision {
                ending = match hit.surface {
                    Surface::Tree => "collided with a tree",
                    Surface::Bush => "collided with a bush",
                    _ => "collided with a person",
                };
                collision = Some([hit.pose.x, hit.pose.y]);
                break;
            }
        }
        let mut tracks: Vec<Track> = by_kind
            .into_iter()
            .map(|(k, v)| Track::dots(v, surface_color(k)))
            .collect();
        let mut walk = Track::line(path, [30, 60, 230]);
        walk.collision = collision;
        tracks.push(walk);
        let top = TopView::default().render(&world, &tracks);
        top.save(out.join(format!("scenario_{n}.png")))?;

        // The camera's view from the start, tiles outlined and labelled by colour.
        let light = Light::default();
        let frame = camera.render(&world, world.start, &light, &mut rng);
        frame.save_png(out.join(format!("camera_{n}_raw.png")))?;
        let mut column = Vec::new();
        for season in vern_sim::Season::ALL {
            let mut w = world.clone();
            w.season = season;
            let f = camera.render(
                &w,
                w.start,
                &light,
                &mut SimRng::stream(seed, 100 + n as u64),
            );
            column.push(f.to_image());
        }
        seasons.push(column);
        let mut img = frame.to_image();
        let truths = frame.tile_truth(&TileGrid::QUADRANTS)?;
        for (i, truth) in truths.iter().enumerate() {
            if let Some(r) = TileGrid::QUADRANTS.tile_rect(i, img.width(), img.height())? {
                let color = match truth.class() {
                    Some(c) if c.is_pliable() => [40, 200, 60],
                    Some(_) => [220, 40, 40],
                    None => [200, 200, 200],
                };
                outline(&mut img, r.u0, r.v0, r.u1, r.v1, color);
            }
        }
        img.save(out.join(format!("camera_{n}.png")))?;
        panels.push((top, img));
        let classes: Vec<String> = truths
            .iter()
            .map(|t| {
                t.class()
                    .map_or("-".to_owned(), |c: VegetationClass| c.name().to_owned())
            })
            .collect();
        println!(
            "scenario {n} ({}): straight walk {ending} at {:.1} s, {:.1} m walked, caught {} times; \
             {} lidar returns, {grass_returns} from grass; camera tiles {}",
            scenario.description(),
            t,
            robot.odometer(),
            robot.entrapments(),
            scan.returns(),
            classes.join("/"),
        );
    }
    // The overview: a column a scenario, its top view over its camera view.
    let w = 300u32;
    let tops: Vec<RgbImage> = panels
        .iter()
        .map(|(t, _)| {
            let h = (t.height() as f64 * w as f64 / t.width() as f64) as u32;
            image::imageops::resize(t, w, h.max(1), image::imageops::FilterType::Triangle)
        })
        .collect();
    let top_h = tops.iter().map(|t| t.height()).max().unwrap_or(0);
    let mut overview = RgbImage::from_pixel(4 * w + 30, top_h + 225 + 10, Rgb([255, 255, 255]));
    for (i, (top, (_, cam))) in tops.iter().zip(&panels).enumerate() {
        let x = i as i64 * (w as i64 + 10);
        image::imageops::replace(&mut overview, top, x, 0);
        let cam = image::imageops::resize(cam, w, 225, image::imageops::FilterType::Triangle);
        image::imageops::replace(&mut overview, &cam, x, top_h as i64 + 10);
    }
    overview.save(out.join("overview.png"))?;
    // The seasons: a row a season, named at its left.
    let (cw, ch) = (seasons[0][0].width(), seasons[0][0].height());
    let label_w = 90;
    let rows = vern_sim::Season::ALL.len() as u32;
    let mut strip = RgbImage::from_pixel(
        label_w + 4 * (cw + 10),
        rows * (ch + 10),
        Rgb([255, 255, 255]),
    );
    for (r, season) in vern_sim::Season::ALL.iter().enumerate() {
        let y = r as u32 * (ch + 10);
        vern_eval::figure::draw_label(&mut strip, 6, y + ch / 2 - 8, season.name());
        for (c, column) in seasons.iter().enumerate() {
            let x = label_w + c as u32 * (cw + 10);
            image::imageops::replace(&mut strip, &column[r], x as i64, y as i64);
        }
    }
    // Half size: the textures keep a PNG of the full one at a megabyte.
    let (w, h) = (strip.width() / 2, strip.height() / 2);
    image::imageops::resize(&strip, w, h, image::imageops::FilterType::Triangle)
        .save(out.join("seasons.png"))?;
    println!("pictures in {}", out.display());
    Ok(())
}

fn surface_color(s: Surface) -> [u8; 3] {
    match s {
        Surface::SparseGrass => [120, 170, 40],
        Surface::DenseGrass => [20, 90, 20],
        Surface::Bush => [140, 110, 0],
        Surface::Tree => [120, 60, 20],
        Surface::Person => [200, 0, 160],
        Surface::Ground | Surface::Sky => [90, 90, 90],
    }
}

fn outline(img: &mut RgbImage, u0: u32, v0: u32, u1: u32, v1: u32, c: [u8; 3]) {
    for u in u0..u1 {
        for v in [v0, v0 + 1, v1 - 2, v1 - 1] {
            img.put_pixel(u, v, Rgb(c));
        }
    }
    for v in v0..v1 {
        for u in [u0, u0 + 1, u1 - 2, u1 - 1] {
            img.put_pixel(u, v, Rgb(c));
        }
    }
}
