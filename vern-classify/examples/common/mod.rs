//! What the classifier's examples share.

use std::process::ExitCode;

/// 0, or 1 after `error: ...` on stderr (clap itself exits with 2 on bad usage).
pub fn exit_code(result: Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
