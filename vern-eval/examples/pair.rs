//! Pairs two runs of `evaluate` world by world (their `trials.jsonl`, or an older
//! `trials.json` list): for each method and family, how many worlds each run got right by each
//! rule (ours: reached, bumps allowed; the paper's: reached without any contact), how many only
//! one of them did (the discordant pairs, which are what a change moved; with 20 worlds an
//! overall rate moves 10-20 points by chance, a paired count much less) with the exact McNemar
//! test's p-value, and the collisions, bumps, freezing and fastest contact of each; then one
//! line a world whose outcome, bumps or freezing changed.
//!
//! ```sh
//! cargo run --release -p vern-eval --example evaluate -- --seed 9000 --methods vern --out before
//! # ... change something ...
//! cargo run --release -p vern-eval --example evaluate -- --seed 9000 --methods vern --out after
//! cargo run --release -p vern-eval --example pair -- before/trials.jsonl after/trials.jsonl
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use serde_json::Value;
use vern_eval::eval::mcnemar_exact;

/// Pairs two evaluate runs of the same worlds, trial by trial.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The first run's trials.jsonl (the "before").
    before: PathBuf,
    /// The second run's trials.jsonl (the "after").
    after: PathBuf,
}

/// One trial's fields that the pairing reads.
#[derive(Clone, Debug)]
struct Trial {
    outcome: String,
    /// Reached without any contact (the paper's success).
    paper_success: bool,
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
        let outcome = v.get("outcome")?.as_str()?.to_owned();
        let bumps = v.get("bumps")?.as_u64()?;
        // Older records have no paper_outcome: reached with no bump is the paper's success.
        let paper_success = match v.get("paper_outcome").and_then(Value::as_str) {
            Some(p) => p == "success",
            None => outcome == "reached" && bumps == 0,
        };
        let t = Trial {
            paper_success,
            outcome,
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
    // A JSON list (trials.json), or one record a line (trials.jsonl).
    let list: Vec<Value> = match serde_json::from_str::<Value>(&text) {
        Ok(Value::Array(list)) => list,
        _ => text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                serde_json::from_str(l)
                    .map_err(|e| format!("{} line {}: not JSON: {e}", path.display(), i + 1))
            })
            .collect::<Result<_, _>>()?,
    };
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
    paper: usize,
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
        self.paper += usize::from(t.paper_success);
        self.collisions += usize::from(t.outcome == "collision");
        self.froze += usize::from(t.froze);
        self.bumps += t.bumps;
        self.bumped_trials += usize::from(t.bumps > 0);
        self.recoveries += t.recoveries;
        self.contact = self.contact.max(t.contact.unwrap_or(0.0));
    }
}

/// A method on a target: pairs, each side's totals, and the discordant pairs.
#[derive(Default)]
struct Group {
    pairs: usize,
    before: Side,
    after: Side,
    /// Worlds only the second run reached, and only the first.
    gained: usize,
    lost: usize,
    /// The same by the paper's rule.
    paper_gained: usize,
    paper_lost: usize,
}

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
        g.pairs += 1;
        g.before.add(b);
        g.after.add(a);
        g.gained += usize::from(a.reached() && !b.reached());
        g.lost += usize::from(b.reached() && !a.reached());
        g.paper_gained += usize::from(a.paper_success && !b.paper_success);
        g.paper_lost += usize::from(b.paper_success && !a.paper_success);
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
        "| method | target | pairs | reached before / after | only after / only before (McNemar p) | paper's success before / after | only after / only before (McNemar p) | collisions | trials with a bump | bumps | freezing | recoveries | fastest contact m/s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for ((method, target), g) in &groups {
        let (b, a) = (&g.before, &g.after);
        println!(
            "| {method} | {target} | {} | {} / {} | {} / {} ({:.3}) | {} / {} | {} / {} ({:.3}) | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} | {:.2} / {:.2} |",
            g.pairs,
            b.reached,
            a.reached,
            g.gained,
            g.lost,
            mcnemar_exact(g.gained, g.lost),
            b.paper,
            a.paper,
            g.paper_gained,
            g.paper_lost,
            mcnemar_exact(g.paper_gained, g.paper_lost),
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
