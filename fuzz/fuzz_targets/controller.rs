#![no_main]
//! `vern_eval::fuzzing::controller` on the fuzzer's bytes.

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    vern_eval::fuzzing::controller(data);
});
