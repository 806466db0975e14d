//! A reduced `evaluate`: one trial per scenario and method with the committed classifier,
//! checking the JSON's shape; then five trials of VERN and DWA in scenario 2, where grass is
//! the only way, checking that VERN beats the baseline.

use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_eval::eval::{
    EvalConfig, Method, Target, WorldFamily, navigator_for, run_all, summaries_json, summarise,
};

#[test]
fn reduced_evaluate_has_the_json_shape_and_vern_beats_dwa_in_scenario_2() {
    let weights = vern_eval::DEFAULT_WEIGHTS;
    let classifier = VegetationClassifier::load(weights, &Device::Cpu).unwrap();
    let cfg = EvalConfig {
        trials: 1,
        ..EvalConfig::default()
    };
    let targets: Vec<Target> = (1..=4).map(|n| Target::scenario(n).unwrap()).collect();
    let results = run_all(&targets, &Method::ALL, &cfg, Some(&classifier), &|_, _| {}).unwrap();
    assert_eq!(results.len(), 4 * Method::ALL.len());
    // Each trial's marks agree with its counts, and its stretches are ordered and apart.
    let mut recovered = 0;
    for r in &results {
        assert_eq!(r.bumps_at.len(), r.bumps, "{} {}", r.method.id(), r.target);
        assert_eq!(
            r.froze,
            !r.freezes.is_empty(),
            "{} {}",
            r.method.id(),
            r.target
        );
        // A recovery that has nothing to do (or fails) on the cycle it starts drives no
        // stretch, so only one way holds: a stretch needs a recovery started.
        assert!(r.recovering.is_empty() || r.recoveries > 0);
        recovered += usize::from(!r.recovering.is_empty());
        for stretches in [&r.freezes, &r.recovering] {
            for w in stretches.windows(2) {
                assert!(w[0][1] < w[1][0], "{stretches:?}");
            }
            assert!(
                stretches
                    .iter()
                    .all(|&[a, b]| 0.0 <= a && a < b && b <= r.time + 1e-9)
            );
        }
    }
    assert!(
        recovered > 0,
        "no trial recovered: the stretches went untested"
    );
    let summaries = summarise(&results);
    let json: serde_json::Value = serde_json::from_str(&summaries_json(&summaries)).unwrap();
    let records = json.as_array().unwrap();
    assert_eq!(records.len(), 4 * Method::ALL.len());
    for r in records {
        let o = r.as_object().unwrap();
        let mut keys: Vec<&str> = o.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            [
                "bump_ci",
                "bump_rate",
                "collision_ci",
                "collision_rate",
                "contact_speed",
                "family",
                "fpr",
                "freezing_ci",
                "freezing_rate",
                "method",
                "norm_traj_length",
                "obstacle_fpr",
                "paper_collision_ci",
                "paper_collision_rate",
                "paper_freezing_ci",
                "paper_freezing_rate",
                "paper_success_ci",
                "paper_success_rate",
                "scenario",
                "success_ci",
                "success_rate",
                "trials"
            ]
        );
        // The paper's three outcomes are a partition of the trials, and its success is ours
        // less the trials with a contact.
        let rate = |k: &str| o[k].as_f64().unwrap();
        let paper = rate("paper_success_rate") + rate("paper_freezing_rate");
        assert!((paper + rate("paper_collision_rate") - 1.0).abs() < 1e-9);
        assert!(rate("paper_success_rate") <= rate("success_rate"));
        assert!(rate("paper_collision_rate") >= rate("collision_rate"));
        assert!(o["family"].is_null());
        // Each rate lies in its interval.
        for (rate, ci) in [
            ("success_rate", "success_ci"),
            ("freezing_rate", "freezing_ci"),
            ("collision_rate", "collision_ci"),
            ("bump_rate", "bump_ci"),
            ("paper_success_rate", "paper_success_ci"),
            ("paper_freezing_rate", "paper_freezing_ci"),
            ("paper_collision_rate", "paper_collision_ci"),
        ] {
            let v = o[rate].as_f64().unwrap();
            let lo = o[ci][0].as_f64().unwrap();
            let hi = o[ci][1].as_f64().unwrap();
            assert!(
                lo <= v && v <= hi && 0.0 <= lo && hi <= 1.0,
                "{rate} {v} in {lo}-{hi}"
            );
        }
        assert!(Method::parse(o["method"].as_str().unwrap()).is_some());
        assert!(["1", "2", "3", "4"].contains(&o["scenario"].as_str().unwrap()));
        assert_eq!(o["trials"].as_u64(), Some(1));
        for k in [
            "success_rate",
            "freezing_rate",
            "collision_rate",
            "bump_rate",
        ] {
            let v = o[k].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{k} = {v}");
        }
        for k in ["fpr", "obstacle_fpr"] {
            if let Some(v) = o[k].as_f64() {
                assert!((0.0..=1.0).contains(&v), "{k} = {v}");
            }
        }
        // The fastest contact of a trial is one the robot's top speed allows.
        if let Some(v) = o["contact_speed"].as_f64() {
            assert!(v > 0.0 && v <= 2.0, "{v}");
        }
        if let Some(v) = o["norm_traj_length"].as_f64() {
            assert!(v > 0.5, "{v}");
        }
    }
    // VERN beats the baseline in scenario 2, where grass is the only way; one trial cannot tell
    // a method that mostly succeeds from one that mostly fails, so this part runs five.
    let cfg = EvalConfig {
        trials: 5,
        ..EvalConfig::default()
    };
    let two = [Target::scenario(2).unwrap()];
    let results = run_all(
        &two,
        &[Method::Vern, Method::Dwa],
        &cfg,
        Some(&classifier),
        &|_, _| {},
    )
    .unwrap();
    let summaries = summarise(&results);
    let rate = |m: Method| {
        summaries
            .iter()
            .find(|s| s.method == m)
            .unwrap()
            .success_rate
    };
    assert_eq!(
        rate(Method::Dwa),
        0.0,
        "DWA crossed the grass: {summaries:?}"
    );
    assert!(rate(Method::Vern) > rate(Method::Dwa), "{summaries:?}");
}

#[test]
fn family_trials_run_one_world_each_and_say_their_family() {
    // DWA needs no classifier and is the quickest method: one world of each family.
    let cfg = EvalConfig {
        trials: 1,
        seed: 7,
        time_limit: 20.0,
        ..EvalConfig::default()
    };
    let targets: Vec<Target> = WorldFamily::ALL.into_iter().map(Target::Family).collect();
    let results = run_all(&targets, &[Method::Dwa], &cfg, None, &|_, _| {}).unwrap();
    assert_eq!(results.len(), 3);
    for (r, f) in results.iter().zip(WorldFamily::ALL) {
        assert_eq!(r.family, Some(f));
        assert_eq!(r.target, f.name());
        // The trial ran the family's first world of the configured seed.
        let world = f.generate(7, 0);
        assert_eq!(
            r.free_way,
            Some(world.free_way(vern_sim::FREE_WAY_CLEARANCE, vern_sim::FREE_WAY_MARGIN))
        );
        assert_eq!(r.buried, !world.buried(vern_sim::SENSOR_HEIGHT).is_empty());
        assert_eq!(r.path[0], [world.start.x, world.start.y]);
    }
    // The paper family runs the four scenarios in turn, by the world's own seed, whatever run
    // the world is part of.
    assert_eq!(
        WorldFamily::Paper.generate(7, 1),
        vern_sim::Scenario::ALL[0].generate(8)
    );
    assert_eq!(
        WorldFamily::Paper.generate(7, 1),
        WorldFamily::Paper.generate(8, 0)
    );
    assert_eq!(
        WorldFamily::Paper.generate(7, 2),
        vern_sim::Scenario::ALL[1].generate(9)
    );
    let json: serde_json::Value =
        serde_json::from_str(&summaries_json(&summarise(&results))).unwrap();
    let families: Vec<&str> = json
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["family"].as_str().unwrap())
        .collect();
    assert_eq!(families, ["paper", "mixed", "occluded"]);
    assert!("forest".parse::<WorldFamily>().is_err());
}

#[test]
fn the_papers_method_runs_without_this_projects_additions() {
    let cfg = EvalConfig::default();
    // The DWA baseline needs no classifier; the paper's method is refused without one.
    assert!(navigator_for(Method::VernPaper, None, &cfg).is_err());
    let classifier = VegetationClassifier::load(vern_eval::DEFAULT_WEIGHTS, &Device::Cpu).unwrap();
    let paper = navigator_for(Method::VernPaper, Some(&classifier), &cfg).unwrap();
    let c = paper.config();
    assert!(c.guide.is_none() && c.occlusion.is_none() && c.bumps.is_none());
    assert!(c.solids.vertical.is_none() && c.solids.continuous.is_none());
    assert!(c.solids.permeability.is_none());
    assert_eq!(c.body_height, 0.0);
    assert_eq!(paper.recovery().map(|r| r.name()), Some("return_to_safe"));
    let vern = navigator_for(Method::Vern, Some(&classifier), &cfg).unwrap();
    let c = vern.config();
    assert!(c.guide.is_some() && c.occlusion.is_some() && c.bumps.is_some());
    assert!(c.solids.vertical.is_some() && c.solids.continuous.is_some());
}

#[test]
fn three_shards_merged_through_their_jsonl_equal_one_run() {
    use vern_eval::eval::{Shard, parse_trials_jsonl, run_shard, trials_jsonl};
    // DWA needs no classifier: two families, two worlds each, short trials.
    let cfg = EvalConfig {
        trials: 2,
        seed: 11,
        time_limit: 8.0,
        ..EvalConfig::default()
    };
    let targets = [
        Target::Family(WorldFamily::Mixed),
        Target::Family(WorldFamily::Occluded),
    ];
    let whole = run_all(&targets, &[Method::Dwa], &cfg, None, &|_, _| {}).unwrap();
    let mut merged = Vec::new();
    for k in 1..=3 {
        let shard = Shard::new(k, 3).unwrap();
        let part = run_shard(&targets, &[Method::Dwa], &cfg, None, shard, &|_, _| {}).unwrap();
        // Each part goes through its file's text, as a job array's would.
        merged.extend(parse_trials_jsonl(&trials_jsonl(&part)).unwrap());
    }
    assert_eq!(merged.len(), whole.len());
    assert_eq!(
        summaries_json(&summarise(&merged)),
        summaries_json(&summarise(&whole))
    );
    let key = |r: &vern_eval::eval::TrialResult| (r.target.clone(), r.trial);
    merged.sort_by_key(key);
    let mut whole = whole;
    whole.sort_by_key(key);
    for (m, w) in merged.iter().zip(&whole) {
        // The records keep everything but the path.
        let w = vern_eval::eval::TrialResult {
            path: Vec::new(),
            ..w.clone()
        };
        assert_eq!(m, &w);
        assert_eq!(m.world_seed, 11 + m.trial as u64);
    }
    assert!(Shard::new(0, 3).is_err() && Shard::new(4, 3).is_err());
}
