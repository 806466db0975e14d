#![no_main]
//! `vern_eval::fuzzing::camera_image` on the fuzzer's bytes.

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vern_eval::fuzzing::camera_image(data);
});
