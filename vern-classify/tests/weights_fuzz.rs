//! Weight files from anywhere: arbitrary and damaged bytes are errors, never panics.

use std::path::PathBuf;

use proptest::prelude::*;
use vern_classify::*;

fn fixture_bytes() -> Vec<u8> {
    std::fs::read(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/small_w050_io.safetensors"),
    )
    .unwrap()
}

fn try_load(bytes: &[u8], tag: u64) -> bool {
    let path = std::env::temp_dir().join(format!(
        "vern-classify-fuzz-{}-{tag}.safetensors",
        std::process::id()
    ));
    std::fs::write(&path, bytes).unwrap();
    let ok = read_safetensors(&path, &best_device()).is_ok();
    std::fs::remove_file(&path).unwrap();
    ok
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn arbitrary_bytes_are_rejected_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256), tag in any::<u64>()) {
        try_load(&bytes, tag);
    }

    #[test]
    fn damaged_files_never_panic(at in 0usize..4096, byte in any::<u8>(), cut in 0usize..8192, tag in any::<u64>()) {
        let mut b = fixture_bytes();
        let i = at % b.len();
        b[i] = byte;
        let n = b.len();
        b.truncate(n - cut.min(n));
        try_load(&b, tag);
    }
}
