//! What the benches that run candle share.

/// Sets candle's CPU thread count once, first thing in `main`.
pub fn set_threads(n: usize) {
    // SAFETY: called first thing in main, before any other thread exists.
    #[allow(unsafe_code)]
    unsafe {
        vern_eval::cli::set_candle_threads(n)
    };
}
