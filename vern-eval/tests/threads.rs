//! The same answer on any thread count: trials run in parallel, each from its own seeds, so
//! one thread and two give the same trial records and the same JSON.

use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_eval::eval::{EvalConfig, Method, Target, run_all, summaries_json, summarise};

#[test]
fn evaluate_writes_the_same_json_on_1_and_2_threads() {
    let classifier = VegetationClassifier::load(vern_eval::DEFAULT_WEIGHTS, &Device::Cpu).unwrap();
    let cfg = EvalConfig {
        trials: 2,
        seed: 3,
        time_limit: 12.0,
        ..EvalConfig::default()
    };
    let targets = [Target::scenario(2).unwrap(), Target::scenario(3).unwrap()];
    let methods = [Method::Dwa, Method::Vern, Method::VernOracle];
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run_all(&targets, &methods, &cfg, Some(&classifier), &|_, _| {}))
            .unwrap()
    };
    let (one, two) = (on(1), on(2));
    assert_eq!(one.len(), 2 * 3 * 2);
    assert_eq!(one, two);
    assert_eq!(
        summaries_json(&summarise(&one)),
        summaries_json(&summarise(&two))
    );
}

#[test]
fn a_nan_or_endless_time_limit_is_invalid_config() {
    for time_limit in [f64::NAN, f64::INFINITY, 1e12] {
        let cfg = EvalConfig {
            time_limit,
            ..EvalConfig::default()
        };
        let e = cfg.validate().unwrap_err();
        assert!(e.to_string().contains("time_limit"), "{e}");
        let r =
            vern_eval::eval::run_trial(&Target::scenario(1).unwrap(), Method::Dwa, 0, &cfg, None);
        assert!(r.is_err());
    }
}
