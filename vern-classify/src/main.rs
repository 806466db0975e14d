//! The `vern-classify` command: `vern-classify --help` lists its subcommands, and
//! `vern-classify <subcommand> --help` each one's flags.

use std::process::ExitCode;

use clap::Parser;
use vern_classify::cli::{Cli, exit_code, set_candle_threads};

fn main() -> ExitCode {
    let cli = Cli::parse();
    // SAFETY: first thing after parsing the flags, before any other thread exists.
    #[allow(unsafe_code)]
    unsafe {
        set_candle_threads(cli.command.compute().threads())
    };
    let (mut out, mut log) = (std::io::stdout(), std::io::stderr());
    exit_code(cli.command.run(&mut out, &mut log).map_err(Into::into))
}
