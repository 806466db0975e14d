//! Pairs two runs of `evaluate` world by world (their `trials.json`): for each method and
//! family, how many worlds each run reached, how many only one of them did (the discordant
//! pairs, which are what a change moved; with 20 worlds an overall rate moves 10-20 points by
//! chance, a paired count much less), and the collisions, bumps, freezing and fastest
//! contact of each; then one line a world whose outcome, bumps or freezing changed (trial K
//! of a family is its world S + K).
//!
//! ```sh
//! cargo run --release -p vern-eval --example evaluate -- --seed 9000 --methods vern --out before
//! # ... change something ...
//! cargo run --release -p vern-eval --example evaluate -- --seed 9000 --methods vern --out after
//! cargo run --release -p vern-eval --example pair -- before/trials.json after/trials.json
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use serde_json::Value;

/// Pairs two evaluate runs of the same worlds, trial by trial.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The first run's trials.json (the "before").
    before: PathBuf,
    /// The second run's trials.json (the "after").
    after: PathBuf,
}

/// One trial's fields that the pairing reads.
#[derive(Clone, Debug)]
struct Trial {
    outcome: String,
    froze: bool,
    bumps: u64,
    contact: Option<f64>,
    recoveries: u64,
    time: f64,
}

impl Trial {
    fn from_json(v: &Value) -> Option<((String, String, u64), Trial)> {
        let key = (
            v.get("method")?.as_str()?.to_owned(),
            v.get("target")?.as_str()?.to_owned(),
            v.get("trial")?.as_u64()?,
        );
        let t = Trial {
            outcome: v.get("outcome")?.as_str()?.to_owned(),
            froze: v.get("froze")?.as_bool()?,
            bumps: v.get("bumps")?.as_u64()?,
            contact: v.get("contact_speed").and_then(Value::as_f64),
            recoveries: v.get("recoveries")?.as_u64()?,
            time: v.get("time")?.as_f64()?,
        };
        Some((key, t))
    }

    fn reached(&self) -> bool {
        self.outcome == "reached"
    }
}

type Run = BTreeMap<(String, String, u64), Trial>;

fn load(path: &PathBuf) -> Result<Run, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", path.display()))?;
    let list = v
        .as_array()
        .ok_or_else(|| format!("{} is not a list of trials", path.display()))?;
    let mut run = Run::new();
    for (i, t) in list.iter().enumerate() {
        let (key, trial) = Trial::from_json(t)
            .ok_or_else(|| format!("{}: record {i} lacks a trial's fields", path.display()))?;
        run.insert(key, trial);
    }
    Ok(run)
}

/// Totals of one side over a group of pairs.
#[derive(Default)]
struct Side {
    reached: usize,
    collisions: usize,
    froze: usize,
    bumps: u64,
    bumped_trials: usize,
    recoveries: u64,
    contact: f64,
}

impl Side {
    fn add(&mut self, t: &Trial) {
        self.reached += usize::from(t.reached());
        self.collisions += usize::from(t.outcome == "collision");
        self.froze += usize::from(t.froze);
        self.bumps += t.bumps;
        self.bumped_trials += usize::from(t.bumps > 0);
        self.recoveries += t.recoveries;
        self.contact = self.contact.max(t.contact.unwrap_or(0.0));
    }
}

/// A method on a target: pairs, each side's totals, worlds only the second run reached, worlds
/// only the first did.
type Group = (usize, Side, Side, usize, usize);

fn main() -> ExitCode {
    let args = Args::parse();
    let (before, after) = match (load(&args.before), load(&args.after)) {
        (Ok(b), Ok(a)) => (b, a),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut groups: BTreeMap<(String, String), Group> = BTreeMap::new();
    let mut changed = Vec::new();
    let mut unpaired = 0usize;
    for (key, b) in &before {
        let Some(a) = after.get(key) else {
            unpaired += 1;
            continue;
        };
        let g = groups.entry((key.0.clone(), key.1.clone())).or_default();
        g.0 += 1;
        g.1.add(b);
        g.2.add(a);
        g.3 += usize::from(a.reached() && !b.reached());
        g.4 += usize::from(b.reached() && !a.reached());
        if a.outcome != b.outcome || a.bumps != b.bumps || a.froze != b.froze {
            changed.push(format!(
                "  {} {} trial {}: {} -> {}, bumps {} -> {}, froze {} -> {}, {:.1} s -> {:.1} s",
                key.0,
                key.1,
                key.2,
                b.outcome,
                a.outcome,
                b.bumps,
                a.bumps,
                b.froze,
                a.froze,
                b.time,
                a.time
            ));
        }
    }
    unpaired += after.keys().filter(|k| !before.contains_key(*k)).count();
    println!(
        "| method | target | pairs | reached before / after | only after / only before | collisions | trials with a bump | bumps | freezing | recoveries | fastest contact m/s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for ((method, target), (n, b, a, gained, lost)) in &groups {
        println!(
            "| {method} | {target} | {n} | {} / {} | {gained} / {lost} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} | {:.2} / {:.2} |",
            b.reached,
            a.reached,
            b.collisions,
            a.collisions,
            b.bumped_trials,
            a.bumped_trials,
            b.bumps,
            a.bumps,
            b.froze,
            a.froze,
            b.recoveries,
            a.recoveries,
            b.contact,
            a.contact
        );
    }
    if unpaired > 0 {
        println!("{unpaired} trials are in only one of the runs (left out)");
    }
    if changed.is_empty() {
        println!("no world changed its outcome, bumps or freezing");
    } else {
        println!("worlds that changed:");
        for line in &changed {
            println!("{line}");
        }
    }
    ExitCode::SUCCESS
}
