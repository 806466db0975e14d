//! Experience: tiles the body crossed are labelled by what it felt, a bump labels one tile a
//! solid, tiles never reached add nothing, the store stays bounded, and the classifier adapts
//! at its own rate and resets.

use std::sync::{Arc, Mutex};

use vern_core::*;
use vern_nav::{CameraInput, Evidence, ExperienceConfig, Navigator, NavigatorConfig, SensorFrame};

/// What the test classifier was asked to learn.
#[derive(Default)]
struct Learnt {
    adapts: Vec<(usize, usize)>,
    resets: usize,
}

/// Calls every tile `calls`; each tile's feature row is `[frame number, tile]`.
struct Recorder {
    calls: VegetationClass,
    frames: f32,
    rows: Vec<f32>,
    learnt: Arc<Mutex<Learnt>>,
}

impl TileClassifier for Recorder {
    fn classify_into(
        &mut self,
        _image: RgbImageView<'_>,
        tiles: TileGrid,
        out: &mut Vec<TileClassification>,
    ) -> Result<()> {
        out.clear();
        self.rows.clear();
        for i in 0..tiles.len() {
            out.push(TileClassification::certain(self.calls));
            self.rows.extend([self.frames, i as f32]);
        }
        self.frames += 1.0;
        Ok(())
    }

    fn features(&self) -> Option<TileFeatures<'_>> {
        Some(TileFeatures {
            rows: &self.rows,
            dim: 2,
        })
    }

    fn adapt(
        &mut self,
        references: &[ExperiencedTile<'_>],
        held_out: &[ExperiencedTile<'_>],
    ) -> Result<bool> {
        assert!(
            references
                .iter()
                .chain(held_out)
                .all(|t| t.features.len() == 2)
        );
        self.learnt
            .lock()
            .unwrap()
            .adapts
            .push((references.len(), held_out.len()));
        Ok(true)
    }

    fn reset_adaptation(&mut self) {
        self.learnt.lock().unwrap().resets += 1;
    }
}

fn navigator(config: ExperienceConfig) -> (Navigator, Arc<Mutex<Learnt>>) {
    navigator_calling(config, VegetationClass::SparseGrass)
}

fn navigator_calling(
    config: ExperienceConfig,
    calls: VegetationClass,
) -> (Navigator, Arc<Mutex<Learnt>>) {
    let learnt = Arc::new(Mutex::new(Learnt::default()));
    let nav = Navigator::standard(NavigatorConfig {
        experience: Some(config),
        ..NavigatorConfig::default()
    })
    .unwrap()
    .with_classifier(Box::new(Recorder {
        calls,
        frames: 0.0,
        rows: Vec::new(),
        learnt: learnt.clone(),
    }));
    (nav, learnt)
}

/// Drives `nav` for `seconds` at 10 Hz over open ground towards a goal far ahead, the
/// commands integrated into the pose and the velocity made `made` times the command;
/// `collided` says on which cycles the body is against a solid (it does not move then).
fn drive(
    nav: &mut Navigator,
    seconds: f64,
    made: f64,
    collided: impl Fn(usize) -> bool,
) -> Pose2<Odom> {
    drive_made(nav, seconds, |_| made, collided)
}

/// As [`drive`], the share of the command made on cycle `k` being `made(k)`.
fn drive_made(
    nav: &mut Navigator,
    seconds: f64,
    made: impl Fn(usize) -> f64,
    collided: impl Fn(usize) -> bool,
) -> Pose2<Odom> {
    let px = vec![90u8; 64 * 48 * 3];
    let image = RgbImageView::new(64, 48, &px).unwrap();
    let mut pose = Pose2::default();
    let mut velocity = Twist2::ZERO;
    for k in 0..(seconds * 10.0).round() as usize {
        let touching = collided(k);
        let out = nav
            .step(
                &SensorFrame {
                    cloud: &[],
                    rings: None,
                    camera: CameraInput::Image(image),
                    pose,
                    velocity: if touching { Twist2::ZERO } else { velocity },
                    time: k as f64 * 0.1,
                    collided: touching,
                },
                Point2::new(100.0, 0.0),
            )
            .unwrap();
        let c = out.command.scaled(made(k));
        velocity = c;
        if !touching {
            let (s, co) = pose.yaw.sin_cos();
            pose = Pose2::new(
                pose.x + 0.1 * (c.vx * co - c.vy * s),
                pose.y + 0.1 * (c.vx * s + c.vy * co),
                pose.yaw + 0.1 * c.wz,
            );
        }
    }
    pose
}

#[test]
fn ground_the_body_crossed_freely_is_sparse_grass_and_slowly_dense() {
    for (made, class, evidence) in [
        (1.0, VegetationClass::SparseGrass, Evidence::Free),
        (0.5, VegetationClass::DenseGrass, Evidence::Slowed),
    ] {
        let (mut nav, learnt) = navigator(ExperienceConfig::default());
        let end = drive(&mut nav, 20.0, made, |_| false);
        assert!(end.x > 5.0, "walked only to {end:?}");
        let exp = nav.experience().unwrap();
        assert!(exp.len() >= 4, "{:?}", exp.stats());
        for t in exp.tiles() {
            assert_eq!((t.class, t.evidence), (class, evidence));
            // Its evidence came after it was seen, from the frame it was seen in.
            assert!(t.time > t.seen_at);
            assert_eq!(t.features[1] as usize, t.tile);
        }
        // Every third tile of a class is held out, each kind bounded by per_class.
        let per_class = ExperienceConfig::default().per_class;
        let labelled = exp.stats().labelled[class.index()];
        let held = exp.tiles().filter(|t| t.held_out).count();
        assert_eq!(held, (labelled / 3).min(per_class));
        assert_eq!(exp.len() - held, (labelled - labelled / 3).min(per_class));
        // 20 s with a 10 s period: it adapted, and at most twice.
        let adapts = learnt.lock().unwrap().adapts.clone();
        assert!((1..=2).contains(&adapts.len()), "{adapts:?}");
        let (refs, held_out) = exp.selection();
        assert_eq!(refs.len() + held_out.len(), exp.len());
    }
}

#[test]
fn free_ground_the_classifier_called_dense_is_not_kept_but_a_solid_is_corrected() {
    // Crossed freely, called dense: sparse, or dense grass crossed at its edge.
    let (mut nav, _) = navigator_calling(ExperienceConfig::default(), VegetationClass::DenseGrass);
    drive(&mut nav, 20.0, 1.0, |_| false);
    let exp = nav.experience().unwrap();
    assert!(exp.is_empty());
    assert!(exp.stats().ambiguous >= 4, "{:?}", exp.stats());
    // Crossed freely, called a bush: the legs say sparse grass.
    let (mut nav, _) = navigator_calling(ExperienceConfig::default(), VegetationClass::Bush);
    drive(&mut nav, 20.0, 1.0, |_| false);
    let exp = nav.experience().unwrap();
    assert!(exp.len() >= 4);
    assert!(exp.tiles().all(|t| t.class == VegetationClass::SparseGrass));
}

#[test]
fn a_tile_never_reached_adds_nothing() {
    let (mut nav, learnt) = navigator(ExperienceConfig {
        pending_for: 5.0,
        ..ExperienceConfig::default()
    });
    // Standing on the spot: the made velocity is zero, and the pose never changes.
    drive(&mut nav, 12.0, 0.0, |_| false);
    let exp = nav.experience().unwrap();
    assert!(exp.is_empty());
    let stats = exp.stats();
    assert!(stats.seen >= 4 * 20);
    // Everything seen more than 5 s ago is gone.
    assert!(exp.pending() <= 4 * 11, "{}", exp.pending());
    assert_eq!(stats.unreached + exp.pending(), stats.seen);
    assert!(learnt.lock().unwrap().adapts.is_empty());
}

#[test]
fn a_bump_labels_one_tile_a_solid_however_long_the_contact() {
    let (mut nav, _) = navigator(ExperienceConfig::default());
    // Contact from 4 s to 6 s: twenty cycles of one bump.
    drive(&mut nav, 8.0, 1.0, |k| (40..60).contains(&k));
    let exp = nav.experience().unwrap();
    let solids: Vec<_> = exp
        .tiles()
        .filter(|t| t.evidence == Evidence::Bump)
        .collect();
    assert_eq!(solids.len(), 1, "{:?}", exp.stats());
    // No trunk in the lidar: a bush.
    assert_eq!(solids[0].class, VegetationClass::Bush);
    assert_eq!(exp.stats().labelled[VegetationClass::Bush.index()], 1);
    assert_eq!(exp.stats().bumps_unused, 0);
}

#[test]
fn ground_the_body_was_caught_on_is_dense_grass() {
    let (mut nav, _) = navigator(ExperienceConfig::default());
    // Walking freely, then held where it stands from 6 s to 9 s (commands without motion:
    // an entrapment, and its recovery), then free again.
    drive_made(
        &mut nav,
        20.0,
        |k| if (60..90).contains(&k) { 0.0 } else { 1.0 },
        |_| false,
    );
    assert!(nav.stats().recoveries >= 1, "{:?}", nav.stats());
    let exp = nav.experience().unwrap();
    let caught: Vec<_> = exp
        .tiles()
        .filter(|t| t.evidence == Evidence::Caught)
        .collect();
    assert!(!caught.is_empty(), "{:?}", exp.stats());
    for t in &caught {
        assert_eq!(t.class, VegetationClass::DenseGrass);
        // The body left the tile after it was held there.
        assert!(t.time > 7.0, "{}", t.time);
    }
    // The ground crossed before the robot was held is what it was: sparse, crossed freely.
    assert!(
        exp.tiles()
            .filter(|t| t.time < 6.0)
            .all(|t| t.evidence == Evidence::Free && t.class == VegetationClass::SparseGrass)
    );
}

#[test]
fn experience_is_bounded_and_survives_a_reset_but_not_reset_experience() {
    let config = ExperienceConfig {
        per_class: 2,
        pending: 24,
        ..ExperienceConfig::default()
    };
    let (mut nav, learnt) = navigator(config);
    drive(&mut nav, 30.0, 1.0, |_| false);
    let exp = nav.experience().unwrap();
    assert!(exp.stats().labelled[0] > 4, "{:?}", exp.stats());
    // Two a class to classify by and two held out.
    assert_eq!(exp.len(), 4);
    assert!(exp.pending() <= 24);
    // The newest stay.
    let newest = exp.tiles().map(|t| t.seen_at).fold(0.0, f64::max);
    assert!(newest > 15.0, "{newest}");
    nav.reset();
    assert_eq!(nav.experience().unwrap().len(), 4);
    assert_eq!(nav.experience().unwrap().pending(), 0);
    nav.reset_experience();
    assert!(nav.experience().unwrap().is_empty());
    assert_eq!(learnt.lock().unwrap().resets, 1);
}

#[test]
fn gathering_without_adapting_and_bad_configs() {
    let (mut nav, learnt) = navigator(ExperienceConfig {
        adapt: false,
        ..ExperienceConfig::default()
    });
    drive(&mut nav, 20.0, 1.0, |_| false);
    assert!(!nav.experience().unwrap().is_empty());
    assert!(learnt.lock().unwrap().adapts.is_empty());
    for bad in [
        ExperienceConfig {
            per_class: 0,
            ..ExperienceConfig::default()
        },
        ExperienceConfig {
            held_out_every: 1,
            ..ExperienceConfig::default()
        },
        ExperienceConfig {
            body_share: 0.0,
            ..ExperienceConfig::default()
        },
        ExperienceConfig {
            adapt_period: f64::NAN,
            ..ExperienceConfig::default()
        },
    ] {
        let err = Navigator::standard(NavigatorConfig {
            experience: Some(bad),
            ..NavigatorConfig::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("experience."), "{err}");
    }
}
