//! What the examples share on the command line: flag values parsed with errors that say what
//! was expected, and errors printed as sentences with their causes. Most of it is the
//! classifier command's ([`vern_classify::cli`]), re-exported here.

use clap::{CommandFactory, FromArgMatches};
pub use vern_classify::cli::{
    available_threads, exit_code, parse_pair, parse_positive, parse_tiles, parse_unit,
    set_candle_threads,
};

/// Parses the process's arguments as `T` under the name `name` (an example's name, shown in
/// its usage line and `--help`); on bad usage, prints clap's message and exits with 2.
pub fn parse_as<T: CommandFactory + FromArgMatches>(name: &'static str) -> T {
    let matches = T::command().name(name).bin_name(name).get_matches();
    T::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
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
