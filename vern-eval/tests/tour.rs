//! A short tour with adaptation: the navigator keeps its experience from world to world, the
//! legs' labels are scored against the label rule, the blocks sum the worlds, and the
//! adapted classifier saves and loads.

use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_eval::eval::EvalConfig;
use vern_eval::tour::{TourConfig, TourMode, TourWorld, blocks, run_tour, tour_plot};

#[test]
fn a_tour_keeps_its_experience_across_worlds_and_scores_the_legs() {
    let classifier = VegetationClassifier::load(vern_eval::DEFAULT_WEIGHTS, &Device::Cpu).unwrap();
    let cfg = TourConfig {
        eval: EvalConfig {
            trials: 2,
            seed: 100,
            time_limit: 25.0,
            ..EvalConfig::default()
        },
        ..TourConfig::default()
    };
    let mut seen = Vec::new();
    let (worlds, nav) =
        run_tour(TourMode::On, &cfg, &classifier, &mut |w| seen.push(w.index)).unwrap();
    assert_eq!(seen, [0, 1]);
    let exp = nav.experience().unwrap();
    let last = worlds[1].experience.unwrap();
    assert_eq!(last, exp.stats());
    // Experience from the first world is still there after the second.
    let first = worlds[0].experience.unwrap();
    assert!(first.labelled.iter().sum::<usize>() > 0, "{first:?}");
    assert!(
        last.seen > first.seen
            && last.labelled.iter().sum::<usize>() >= first.labelled.iter().sum::<usize>()
    );
    // Every tile the legs labelled in a world is scored or counted unscored.
    let labelled: usize = last.labelled.iter().sum();
    let scored: usize = worlds
        .iter()
        .map(|w| w.legs.iter().flatten().sum::<usize>() + w.legs_unscored)
        .sum();
    assert_eq!(scored, labelled);
    assert_eq!(worlds[1].kept.iter().sum::<usize>(), exp.len());
    let b = blocks(&worlds, 5);
    assert_eq!(b.len(), 1);
    assert_eq!(b[0].trials, 2);
    let tiles: usize = worlds
        .iter()
        .map(|w| w.result.confusion.iter().flatten().sum::<usize>())
        .sum();
    assert_eq!(
        b[0].metrics.confusion.iter().flatten().sum::<usize>(),
        tiles
    );
    let json = b[0].to_json();
    assert_eq!(json["paper_success"]["n"], 2);
    assert!(worlds[0].to_json()["trial"]["outcome"].is_string());
    for w in &worlds {
        let back = TourWorld::from_json(&w.to_json()).unwrap();
        assert_eq!((back.mode, back.index), (w.mode, w.index));
        assert_eq!(
            (back.experience, back.kept, back.legs),
            (w.experience, w.kept, w.legs)
        );
        assert_eq!(back.legs_unscored, w.legs_unscored);
        assert_eq!(back.result.confusion, w.result.confusion);
    }
    assert!(TourWorld::from_json(&serde_json::json!({"mode": "on"})).is_err());
    let plot = tour_plot(&b, "test");
    assert!(plot.width() > 300 && plot.height() > 200);
    // The classifier adapted to the same experience saves, loads and classifies alike.
    let mut adapted = classifier.clone();
    let (refs, held) = exp.selection();
    let summary = adapted.adapt(&refs, &held).unwrap();
    assert_eq!(summary.experienced.iter().sum::<usize>(), refs.len());
    let dir = std::env::temp_dir().join(format!("vern-tour-adapted-{}", std::process::id()));
    adapted.save(&dir).unwrap();
    let loaded = VegetationClassifier::load(&dir, &Device::Cpu).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(loaded.adaptation(), Some(summary));
}

#[test]
fn tour_modes_parse_by_id() {
    for m in TourMode::ALL {
        assert_eq!(m.id().parse::<TourMode>(), Ok(m));
    }
    assert!(
        "sometimes"
            .parse::<TourMode>()
            .unwrap_err()
            .contains("trained, off, on")
    );
}
