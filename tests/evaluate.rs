//! A reduced `evaluate`: one trial per scenario and method with the committed classifier;
//! checks the JSON's shape and that VERN beats the DWA baseline where grass is the only way.

use vern::eval::{EvalConfig, Method, Target, run_all, summaries_json, summarise};
use vern_classify::{VegetationClassifier, candle_core::Device};

#[test]
fn reduced_evaluate_has_the_json_shape_and_vern_beats_dwa_in_scenario_2() {
    let weights = concat!(env!("CARGO_MANIFEST_DIR"), "/weights/vern-small");
    let classifier = VegetationClassifier::load(weights, &Device::Cpu).unwrap();
    let cfg = EvalConfig {
        trials: 1,
        ..EvalConfig::default()
    };
    let targets: Vec<Target> = (1..=4).map(|n| Target::scenario(n).unwrap()).collect();
    let results = run_all(&targets, &Method::ALL, &cfg, Some(&classifier), &|_, _| {}).unwrap();
    assert_eq!(results.len(), 4 * Method::ALL.len());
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
                "collision_rate",
                "fpr",
                "freezing_rate",
                "method",
                "norm_traj_length",
                "scenario",
                "success_rate",
                "trials"
            ]
        );
        assert!(Method::parse(o["method"].as_str().unwrap()).is_some());
        assert!(["1", "2", "3", "4"].contains(&o["scenario"].as_str().unwrap()));
        assert_eq!(o["trials"].as_u64(), Some(1));
        for k in ["success_rate", "freezing_rate", "collision_rate"] {
            let v = o[k].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{k} = {v}");
        }
        if let Some(v) = o["fpr"].as_f64() {
            assert!((0.0..=1.0).contains(&v));
        }
        if let Some(v) = o["norm_traj_length"].as_f64() {
            assert!(v > 0.5, "{v}");
        }
    }
    let rate = |m: &str| {
        records
            .iter()
            .find(|r| r["method"] == m && r["scenario"] == "2")
            .and_then(|r| r["success_rate"].as_f64())
            .unwrap()
    };
    assert!(
        rate("vern") > rate("dwa"),
        "VERN {} vs DWA {} in scenario 2",
        rate("vern"),
        rate("dwa")
    );
}
