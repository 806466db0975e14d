//! What the examples share on the command line: flag values parsed with errors that say what
//! was expected, and errors printed as sentences with their causes.

use std::error::Error;
use std::io::Write;
use std::process::ExitCode;

use vern_core::TileGrid;

/// Runs an example's body and turns its outcome into the process's exit code: 0, or 1 after
/// `error: ...` and each cause on stderr. (clap itself exits with 2 on bad usage.)
pub fn exit_code(result: Result<(), Box<dyn Error>>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let mut err = std::io::stderr();
            let mut said = e.to_string();
            let _ = writeln!(err, "error: {said}");
            let mut cause = e.source();
            while let Some(c) = cause {
                // Many errors already say their cause in their own message.
                let because = c.to_string();
                if !said.contains(&because) {
                    let _ = writeln!(err, "  because: {because}");
                    said.push_str(&because);
                }
                cause = c.source();
            }
            ExitCode::FAILURE
        }
    }
}

/// `"AxB"` as two positive whole numbers (`"2x2"`, `"192x144"`).
///
/// # Errors
/// A sentence naming the value and the form expected.
///
/// # Examples
/// ```
/// assert_eq!(vern_eval::cli::parse_pair("192x144"), Ok((192, 144)));
/// assert!(vern_eval::cli::parse_pair("192").is_err());
/// ```
pub fn parse_pair(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?} is not two positive whole numbers like 2x2");
    let (a, b) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let a: u32 = a.trim().parse().map_err(|_| bad())?;
    let b: u32 = b.trim().parse().map_err(|_| bad())?;
    if a == 0 || b == 0 {
        return Err(bad());
    }
    Ok((a, b))
}

/// `"RxC"` as a tile grid of R rows and C columns.
///
/// # Errors
/// As [`parse_pair`].
pub fn parse_tiles(s: &str) -> Result<TileGrid, String> {
    let (rows, cols) = parse_pair(s)?;
    TileGrid::new(rows as usize, cols as usize).map_err(|e| e.to_string())
}

/// A finite number of seconds above zero (`"90"`, `"0.5"`).
///
/// # Errors
/// A sentence naming the value when it is no number, not finite or not positive.
///
/// # Examples
/// ```
/// assert_eq!(vern_eval::cli::parse_seconds("90"), Ok(90.0));
/// assert!(vern_eval::cli::parse_seconds("NaN").is_err());
/// assert!(vern_eval::cli::parse_seconds("inf").is_err());
/// ```
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a finite number of seconds above 0")),
    }
}

/// A number in `[0, 1]` (a share or a fraction).
///
/// # Errors
/// A sentence naming the value when it is no number or outside `[0, 1]`.
pub fn parse_unit(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a number from 0 to 1")),
    }
}

/// A finite number above zero.
///
/// # Errors
/// A sentence naming the value when it is no number, not finite or not positive.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a finite number above 0")),
    }
}

/// Sets `RAYON_NUM_THREADS` to `n` unless the environment already sets it. candle reads it
/// before every CPU matrix product and, when it is unset, works the count out from the system
/// each time (two to three times slower on small products).
///
/// # Safety
/// Call it first thing in `main`, before any other thread exists: it changes the process's
/// environment.
#[allow(unsafe_code)]
pub unsafe fn set_candle_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: the caller guarantees no other thread reads the environment now.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.max(1).to_string()) };
    }
}

/// The threads this process may use: [`std::thread::available_parallelism`], or 1 when the
/// platform cannot tell.
pub fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
