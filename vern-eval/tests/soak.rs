//! The soak's CI length: 10 000 cycles (about 17 simulated minutes, through several worlds) of
//! one navigator, every memory under its documented bound at every sample, and resident memory
//! no higher at the end than a little above its level after warm-up. The 100 000-cycle soak is
//! `cargo run --release -p vern-eval --example soak`.

use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_eval::soak::{SoakSample, soak};

#[test]
fn ten_thousand_cycles_keep_every_memory_bounded_and_resident_memory_flat() {
    let classifier = VegetationClassifier::load(vern_eval::DEFAULT_WEIGHTS, &Device::Cpu).unwrap();
    let mut samples: Vec<SoakSample> = Vec::new();
    let bounds = soak(10_000, 500, &classifier, &mut |s| samples.push(*s)).unwrap();
    assert_eq!(samples.len(), 20);
    let last = samples[samples.len() - 1];
    assert_eq!(last.cycle, 10_000);
    assert!(last.worlds >= 2, "{last:?}");
    for s in &samples {
        assert_eq!(bounds.broken_by(s), None, "{s:?}");
    }
    // Something is held: the memories are in use, not bypassed.
    assert!(samples.iter().any(|s| s.solids.0 + s.solids.1 > 0));
    assert!(samples.iter().any(|s| s.monitor > 0 && s.safe_points > 0));
    let resident: Vec<u64> = samples.iter().filter_map(|s| s.resident_kib).collect();
    if let (Some(&warm), Some(&end)) = (resident.get(5), resident.last()) {
        // A leak of 1 KiB a cycle would add 5 MiB over the last 5000 cycles.
        assert!(
            end <= warm + 4 * 1024,
            "resident {warm} KiB after warm-up, {end} KiB at the end"
        );
    }
}
