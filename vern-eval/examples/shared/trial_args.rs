//! The flags that pick one trial of `evaluate`, shared by the examples that replay one.

use std::path::PathBuf;

use vern_classify::DeviceChoice;
use vern_eval::eval::{Method, Target, WorldFamily};

/// Which trial: a scenario, a family's world or a world file, the trial's index, the base
/// seed, the method and the classifier folder.
#[derive(Debug, clap::Args)]
pub struct TrialArgs {
    /// The generated scenario, 1 to 4.
    #[arg(long, value_name = "N", default_value_t = 2,
          value_parser = clap::value_parser!(u8).range(1..=4), conflicts_with = "world")]
    pub scenario: u8,
    /// A world file instead of a generated scenario.
    #[arg(long, value_name = "FILE")]
    pub world: Option<PathBuf>,
    /// A family's world instead (paper, mixed, occluded): world S + K of --seed S and
    /// --trial K, as evaluate --family runs them.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["world", "scenario"])]
    pub family: Option<WorldFamily>,
    /// The trial's index, as evaluate numbers them.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub trial: usize,
    /// The base seed, as evaluate's --seed (for a family, the first world's seed).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// The method, by id.
    #[arg(long, value_name = "ID", default_value = "vern")]
    pub method: Method,
    /// The classifier folder [default: the committed weights/vern-small].
    #[arg(long, value_name = "DIR")]
    pub weights: Option<PathBuf>,
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    pub device: DeviceChoice,
}

impl TrialArgs {
    /// The scenario or world file.
    pub fn target(&self) -> Result<Target, Box<dyn std::error::Error>> {
        Ok(match (&self.world, self.family) {
            (Some(path), _) => Target::world_file(path)?,
            (None, Some(f)) => Target::Family(f),
            (None, None) => Target::scenario(self.scenario).ok_or("scenarios are 1 to 4")?,
        })
    }

    /// The classifier folder.
    pub fn weights(&self) -> PathBuf {
        self.weights
            .clone()
            .unwrap_or_else(|| PathBuf::from(vern_eval::DEFAULT_WEIGHTS))
    }
}
