//! The soak: one navigator with the committed classifier driving a simulated robot goal after
//! goal through the paper's four scenarios and a `mixed` world in turn, for `--cycles` cycles
//! (10 Hz), its memories and the process's resident memory sampled every `--every` cycles into
//! a CSV; at the end it checks every memory against its documented bound and resident memory
//! against the first sample after warm-up, and exits 1 when either fails.
//!
//! ```sh
//! cargo run --release -p vern-eval --example soak -- --cycles 100000
//! ```

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::{DeviceChoice, VegetationClassifier};
use vern_eval::cli;
use vern_eval::progress::ProgressBar;
use vern_eval::soak::{SoakSample, soak};

/// Runs one navigator for many cycles and checks that its memory stays bounded.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Cycles to run (10 per simulated second).
    #[arg(long, value_name = "N", default_value_t = 100_000)]
    cycles: usize,
    /// Cycles between samples.
    #[arg(long, value_name = "N", default_value_t = 1000,
          value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// Samples taken before resident memory is compared (warm-up: the allocator's pools and
    /// the memories fill).
    #[arg(long, value_name = "N", default_value_t = 10)]
    warm_up: usize,
    /// Resident memory may grow by at most this much after warm-up, MiB.
    #[arg(long, value_name = "MIB", default_value_t = 16)]
    growth: u64,
    /// The classifier folder.
    #[arg(long, value_name = "DIR", default_value = vern_eval::DEFAULT_WEIGHTS)]
    weights: PathBuf,
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// The CSV of samples.
    #[arg(long, value_name = "PATH", default_value = "out/soak.csv")]
    csv: PathBuf,
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let classifier = VegetationClassifier::load(&args.weights, &args.device.open()?)?;
    if let Some(dir) = args.csv.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&args.csv)?);
    writeln!(
        csv,
        "cycle,time_s,worlds,reached,solids_vertical,solids_continuous,blind_zone,monitor,safe_points,unsafe_spots,resident_kib"
    )?;
    let mut samples: Vec<SoakSample> = Vec::new();
    let mut bar = ProgressBar::new("cycles", args.cycles);
    let mut io_error = None;
    let bounds = soak(args.cycles, args.every as usize, &classifier, &mut |s| {
        let r = writeln!(
            csv,
            "{},{:.1},{},{},{},{},{},{},{},{},{}",
            s.cycle,
            s.time,
            s.worlds,
            s.reached,
            s.solids.0,
            s.solids.1,
            s.blind_zone,
            s.monitor,
            s.safe_points,
            s.unsafe_spots,
            s.resident_kib.map_or(String::new(), |k| k.to_string())
        );
        if let Err(e) = r {
            io_error.get_or_insert(e);
        }
        samples.push(*s);
        bar.set(s.cycle, &mut std::io::stderr());
    })?;
    if let Some(e) = io_error {
        return Err(e.into());
    }
    csv.flush()?;
    let max = |f: fn(&SoakSample) -> usize| samples.iter().map(f).max().unwrap_or(0);
    let last = samples.last().copied().unwrap_or_default();
    println!(
        "{} cycles ({:.0} s simulated), {} worlds, {} goals reached; samples in {}",
        last.cycle,
        last.time,
        last.worlds,
        last.reached,
        args.csv.display()
    );
    println!(
        "most held: solids {} + {} (bound {} each), blind zone {} (bound {}), monitor {} (bound {}), safe points {} (bound {}), unsafe spots {} (bound {})",
        max(|s| s.solids.0),
        max(|s| s.solids.1),
        bounds.solids,
        max(|s| s.blind_zone),
        bounds.blind_zone,
        max(|s| s.monitor),
        bounds.monitor,
        max(|s| s.safe_points),
        bounds.safe_points,
        max(|s| s.unsafe_spots),
        bounds.unsafe_spots
    );
    if let Some((s, name)) = samples
        .iter()
        .find_map(|s| bounds.broken_by(s).map(|n| (s, n)))
    {
        return Err(format!("{name} broke its bound at cycle {}: {s:?}", s.cycle).into());
    }
    let resident: Vec<u64> = samples.iter().filter_map(|s| s.resident_kib).collect();
    if let (Some(&after_warm_up), Some(&peak)) = (
        resident.get(args.warm_up.min(resident.len().saturating_sub(1))),
        resident.iter().max(),
    ) {
        println!(
            "resident memory: {} MiB after warm-up (sample {}), {} MiB at most, {} MiB at the end",
            after_warm_up / 1024,
            args.warm_up,
            peak / 1024,
            resident.last().copied().unwrap_or(0) / 1024
        );
        let end = resident.last().copied().unwrap_or(0);
        if end > after_warm_up + args.growth * 1024 {
            return Err(format!(
                "resident memory grew by {} MiB after warm-up, more than {} MiB",
                (end - after_warm_up) / 1024,
                args.growth
            )
            .into());
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}
