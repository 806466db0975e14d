//! What the benches that run candle share.

/// candle reads `RAYON_NUM_THREADS` before every CPU matrix product and, unset, works the
/// count out from the system each time: set it once, first thing in `main`.
#[allow(unsafe_code)]
pub fn set_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: first thing in main, before any other thread exists.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.to_string()) };
    }
}
