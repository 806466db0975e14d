//! The presets: VERN-rs (the default), the paper's method as written, and the paper's DWA
//! baseline; and the list of what VERN-rs adds to the paper, read off any config.

use vern_costmap::{PlanOn, SolidLayerConfig, VegetationConfig};
use vern_planner::{Critic, DwaConfig, WeightedCritic};
use vern_recovery::{FallbackConfig, RecoveryConfig};

use super::config::{Confidence, NavigatorConfig};

/// What VERN-rs adds to the paper's method, each one a setting that
/// [`NavigatorConfig::paper`] leaves off; [`NavigatorConfig::additions`] reads them off a
/// config.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Addition {
    /// Each cell keeps the class its tile last gave it ([`VegetationConfig::memory_fade_s`]):
    /// grass beside and behind the robot stays pliable.
    ClassMemory,
    /// An obstacle's cells judged by the tile that shows its body too, the costlier verdict
    /// winning ([`NavigatorConfig::body_height`]).
    BodyHeightTile,
    /// Vertical surfaces above the grass found and kept lethal
    /// ([`SolidLayerConfig::vertical`]).
    VerticalSurfaces,
    /// Continuous surfaces along a ring found and kept lethal
    /// ([`SolidLayerConfig::continuous`]).
    ContinuousSurfaces,
    /// Cells that end every ray reaching them found and kept lethal
    /// ([`SolidLayerConfig::permeability`]).
    ImpermeableCells,
    /// A guide path round lethal cells whose carrot the planner heads for
    /// ([`NavigatorConfig::guide`]).
    GuidePath,
    /// Hidden ground: grass the tiles cleared costs a little more, and the planner plans
    /// within a limit that brakes to a bump's speed before it ([`NavigatorConfig::occlusion`]).
    HiddenGround,
    /// Cells lethal only by their tile's class that the lidar shows taller than a bush are
    /// doubted ([`OcclusionConfig::doubt_tall_solids`](vern_costmap::OcclusionConfig::doubt_tall_solids)).
    DoubtTallSolids,
    /// A bump marks a solid at the body's edge, kept lethal ([`NavigatorConfig::bumps`]).
    BumpMemory,
    /// The dynamic window centred on the last command rather than the measured velocity
    /// ([`NavigatorConfig::window_from_command`]).
    WindowFromCommand,
    /// Fox's clearance term among the planner's critics ([`Critic::Clearance`]).
    ClearanceCritic,
    /// Progress along the guide path among the planner's critics
    /// ([`Critic::PathProgress`]).
    PathProgressCritic,
    /// A calibrated confidence instead of `exp(-alpha d)` ([`Confidence::Classifier`]).
    CalibratedConfidence,
    /// Freezing after a few cycles of `V_r` empty, not the first
    /// ([`MonitorConfig::frozen_for`](vern_recovery::MonitorConfig::frozen_for)).
    FreezeDebounce,
    /// Freezing by no progress over a window
    /// ([`MonitorConfig::freeze_window`](vern_recovery::MonitorConfig::freeze_window)).
    NoProgressTest,
    /// Freezing by a planner that stands
    /// ([`MonitorConfig::stand_window`](vern_recovery::MonitorConfig::stand_window)).
    StandingTest,
    /// Entrapment by a path under a share of the distance commanded
    /// ([`MonitorConfig::trap_ratio`](vern_recovery::MonitorConfig::trap_ratio)).
    TrapRatioTest,
    /// A bump starts a recovery
    /// ([`MonitorConfig::collisions`](vern_recovery::MonitorConfig::collisions)).
    BumpRecovery,
    /// A step aside across the heading among the fallbacks
    /// ([`vern_recovery::StepAside`]).
    StepAside,
    /// A stalled return steps aside once
    /// ([`ReturnConfig::stall`](vern_recovery::ReturnConfig::stall)).
    StalledReturnStep,
    /// A safe point given up is followed by the next
    /// ([`ReturnConfig::retry`](vern_recovery::ReturnConfig::retry)).
    ReturnRetry,
    /// Fallbacks beyond the return: back off a bump, back up, wait
    /// ([`FallbackConfig`]).
    OtherFallbacks,
    /// Camera tiles labelled by what the body met on their ground, and the classifier
    /// adapted to them ([`NavigatorConfig::experience`]).
    Experience,
}

impl Addition {
    /// Every addition, in the order of the list above.
    pub const ALL: [Addition; 23] = [
        Addition::ClassMemory,
        Addition::BodyHeightTile,
        Addition::VerticalSurfaces,
        Addition::ContinuousSurfaces,
        Addition::ImpermeableCells,
        Addition::GuidePath,
        Addition::HiddenGround,
        Addition::DoubtTallSolids,
        Addition::BumpMemory,
        Addition::WindowFromCommand,
        Addition::ClearanceCritic,
        Addition::PathProgressCritic,
        Addition::CalibratedConfidence,
        Addition::FreezeDebounce,
        Addition::NoProgressTest,
        Addition::StandingTest,
        Addition::TrapRatioTest,
        Addition::BumpRecovery,
        Addition::StepAside,
        Addition::StalledReturnStep,
        Addition::ReturnRetry,
        Addition::OtherFallbacks,
        Addition::Experience,
    ];
}

/// The confidence sharpness of the paper's preset: the paper gives none, and the committed
/// classifiers were trained with this one.
const PAPER_ALPHA: f32 = 2.0;

impl NavigatorConfig {
    /// The paper's method as written (VERN, Sec. III-V): three lidar slices, `clear()` with the
    /// tile's height, `C_VA` judged by the tile that shows an obstacle's foot, the Dynamic
    /// Window planner with the paper's three terms (heading, obstacle, velocity) and its
    /// cautious limits, `kappa = exp(-alpha d)`, freezing as `V_r` empty and entrapment as a
    /// command without motion, and the return to the safe point nearest the goal. Nothing of
    /// [`Addition`]; where the paper gives no value (the grid, the bands, the weights, the
    /// windows, `alpha`), VERN-rs's stated defaults. Its lidar cost maps keep what the lidar
    /// saw in its blind zone, as any cost map that clears only the cells its rays cross does
    /// ([`NavigatorConfig::obstacle_memory`]): without it a bush closer than the lowest ring
    /// reaches vanishes, and a DWA walks into it.
    ///
    /// # Examples
    /// ```
    /// use vern_nav::NavigatorConfig;
    /// assert!(NavigatorConfig::paper().additions().is_empty());
    /// assert!(!NavigatorConfig::default().additions().is_empty());
    /// ```
    pub fn paper() -> Self {
        let defaults = Self::default();
        Self {
            solids: SolidLayerConfig {
                vertical: None,
                continuous: None,
                permeability: None,
                ..defaults.solids
            },
            confidence: Confidence::Distance { alpha: PAPER_ALPHA },
            body_height: 0.0,
            vegetation: VegetationConfig {
                memory_fade_s: None,
                ..defaults.vegetation
            },
            window_from_command: false,
            guide: None,
            occlusion: None,
            bumps: None,
            planner: DwaConfig {
                critics: paper_critics(),
                ..DwaConfig::spot()
            },
            recovery: Some(RecoveryConfig::paper()),
            ..defaults
        }
    }

    /// The paper's DWA baseline: Fox, Burgard and Thrun's Dynamic Window planner (heading,
    /// clearance and velocity) on the lowest lidar slice `C_low`, every return an obstacle,
    /// with no classifier's say and no recovery; the slice keeps its blind zone as the
    /// paper's preset does.
    ///
    /// # Examples
    /// ```
    /// use vern_nav::{NavigatorConfig, PlanOn};
    /// let dwa = NavigatorConfig::dwa_baseline();
    /// assert_eq!(dwa.plan_on, PlanOn::LidarLow);
    /// assert!(dwa.recovery.is_none());
    /// ```
    pub fn dwa_baseline() -> Self {
        let paper = Self::paper();
        Self {
            plan_on: PlanOn::LidarLow,
            planner: DwaConfig {
                critics: vec![
                    WeightedCritic::new(Critic::Heading, 1.0),
                    WeightedCritic::new(Critic::Clearance, 0.5),
                    WeightedCritic::new(Critic::Velocity, 1.0),
                ],
                ..DwaConfig::spot()
            },
            recovery: None,
            ..paper
        }
    }

    /// Which of VERN-rs's additions to the paper this config turns on, in
    /// [`Addition::ALL`]'s order.
    pub fn additions(&self) -> Vec<Addition> {
        Addition::ALL.into_iter().filter(|a| self.has(*a)).collect()
    }

    fn has(&self, addition: Addition) -> bool {
        let critic = |c: Critic| self.planner.critics.iter().any(|w| w.critic == c);
        let monitor = self.recovery.as_ref().map(|r| r.monitor);
        let fallbacks = self.recovery.as_ref().map_or(&[][..], |r| &r.fallbacks[..]);
        let returns = || {
            fallbacks.iter().filter_map(|f| match f {
                FallbackConfig::ReturnToSafe(r) => Some(r),
                _ => None,
            })
        };
        match addition {
            Addition::ClassMemory => self.vegetation.memory_fade_s.is_some(),
            Addition::BodyHeightTile => self.body_height > 0.0,
            Addition::VerticalSurfaces => self.solids.vertical.is_some(),
            Addition::ContinuousSurfaces => self.solids.continuous.is_some(),
            Addition::ImpermeableCells => self.solids.permeability.is_some(),
            Addition::GuidePath => self.guide.is_some(),
            Addition::HiddenGround => self.occlusion.is_some(),
            Addition::DoubtTallSolids => self.occlusion.is_some_and(|o| o.doubt_tall_solids),
            Addition::BumpMemory => self.bumps.is_some(),
            Addition::WindowFromCommand => self.window_from_command,
            Addition::ClearanceCritic => critic(Critic::Clearance),
            Addition::PathProgressCritic => critic(Critic::PathProgress),
            Addition::CalibratedConfidence => self.confidence == Confidence::Classifier,
            Addition::FreezeDebounce => monitor.is_some_and(|m| m.frozen_for > 0.0),
            Addition::NoProgressTest => monitor.is_some_and(|m| m.freeze_window.is_some()),
            Addition::StandingTest => monitor.is_some_and(|m| m.stand_window.is_some()),
            Addition::TrapRatioTest => monitor.is_some_and(|m| m.trap_ratio.is_some()),
            Addition::BumpRecovery => monitor.is_some_and(|m| m.collisions),
            Addition::StepAside => fallbacks
                .iter()
                .any(|f| matches!(f, FallbackConfig::StepAside(_))),
            Addition::StalledReturnStep => returns().any(|r| r.stall.is_some()),
            Addition::ReturnRetry => returns().any(|r| r.retry),
            Addition::OtherFallbacks => fallbacks.iter().any(|f| {
                matches!(
                    f,
                    FallbackConfig::BackOff(_)
                        | FallbackConfig::BackUp(_)
                        | FallbackConfig::Wait { .. }
                )
            }),
            Addition::Experience => self.experience.is_some(),
        }
    }
}

/// The paper's objective: heading, the obstacle sum and velocity, with the Spot preset's
/// weights.
fn paper_critics() -> Vec<WeightedCritic> {
    vec![
        WeightedCritic::new(Critic::Heading, 1.0),
        WeightedCritic::new(Critic::Obstacle, 0.5),
        WeightedCritic::new(Critic::Velocity, 1.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_preset_has_no_addition() {
        assert_eq!(NavigatorConfig::paper().additions(), []);
        assert!(NavigatorConfig::paper().validate().is_ok());
        assert!(NavigatorConfig::dwa_baseline().validate().is_ok());
    }

    /// Each addition is read off its own setting: turned on alone over the paper's preset, it
    /// is the one addition listed. The impermeable cells and the experience are the
    /// additions the default leaves off.
    #[test]
    fn each_addition_is_read_off_its_own_setting() {
        let vern = NavigatorConfig::default();
        let on = vern.additions();
        let off: Vec<Addition> = Addition::ALL
            .into_iter()
            .filter(|a| !on.contains(a))
            .collect();
        assert_eq!(off, [Addition::ImpermeableCells, Addition::Experience]);
        let paper = NavigatorConfig::paper;
        let alone = |a: Addition| -> NavigatorConfig {
            let mut c = paper();
            let rec = c.recovery.as_mut().expect("the paper recovers");
            match a {
                Addition::ClassMemory => c.vegetation = vern.vegetation,
                Addition::BodyHeightTile => c.body_height = vern.body_height,
                Addition::VerticalSurfaces => c.solids.vertical = vern.solids.vertical,
                Addition::ContinuousSurfaces => c.solids.continuous = vern.solids.continuous,
                Addition::ImpermeableCells => {
                    c.solids.permeability = Some(vern_costmap::PermeabilityConfig::default())
                }
                Addition::GuidePath => c.guide = vern.guide,
                Addition::HiddenGround => {
                    c.occlusion = vern.occlusion.map(|o| vern_costmap::OcclusionConfig {
                        doubt_tall_solids: false,
                        ..o
                    })
                }
                Addition::DoubtTallSolids => {
                    // The doubt lives in the hidden ground: both on, the doubt alone counted
                    // over the hidden ground alone.
                    c.occlusion = vern.occlusion;
                }
                Addition::BumpMemory => c.bumps = vern.bumps,
                Addition::WindowFromCommand => c.window_from_command = true,
                Addition::ClearanceCritic => c
                    .planner
                    .critics
                    .push(WeightedCritic::new(Critic::Clearance, 0.5)),
                Addition::PathProgressCritic => c
                    .planner
                    .critics
                    .push(WeightedCritic::new(Critic::PathProgress, 1.0)),
                Addition::CalibratedConfidence => c.confidence = Confidence::Classifier,
                Addition::FreezeDebounce => rec.monitor.frozen_for = 0.25,
                Addition::NoProgressTest => rec.monitor.freeze_window = Some(5.0),
                Addition::StandingTest => rec.monitor.stand_window = Some(2.5),
                Addition::TrapRatioTest => rec.monitor.trap_ratio = Some(0.15),
                Addition::BumpRecovery => rec.monitor.collisions = true,
                Addition::StepAside => rec
                    .fallbacks
                    .insert(0, FallbackConfig::StepAside(Default::default())),
                Addition::StalledReturnStep | Addition::ReturnRetry => {
                    if let Some(FallbackConfig::ReturnToSafe(r)) = rec.fallbacks.first_mut() {
                        if a == Addition::ReturnRetry {
                            r.retry = true;
                        } else {
                            r.stall = Some(1.5);
                        }
                    }
                }
                Addition::OtherFallbacks => {
                    rec.fallbacks.push(FallbackConfig::Wait { seconds: 2.0 })
                }
                Addition::Experience => c.experience = Some(crate::ExperienceConfig::default()),
            }
            c
        };
        for a in Addition::ALL {
            let listed = alone(a).additions();
            let expected: &[Addition] = if a == Addition::DoubtTallSolids {
                &[Addition::HiddenGround, Addition::DoubtTallSolids]
            } else {
                std::slice::from_ref(&a)
            };
            assert_eq!(listed, expected, "{a:?}");
        }
    }

    /// The crate docs list every addition.
    #[test]
    fn the_crate_docs_list_every_addition() {
        let docs = include_str!("../lib.rs");
        for a in Addition::ALL {
            let name = format!("Addition::{a:?}");
            assert!(docs.contains(&name), "the crate docs do not list {name}");
        }
    }
}
