//! The recovery chain: the monitor, the memories and the fallbacks, tried in order. It
//! implements vern-core's [`RecoveryBehavior`], so a navigator holds it as
//! `Box<dyn RecoveryBehavior>` and another stack can swap it.

use vern_core::{
    Grid, Observation, Odom, Phenomenon, Pose2, RecoveryBehavior, RecoveryFailure, RecoveryRequest,
    RecoveryStep, UnsafeSpot,
};

use crate::error::{RecoveryError, Result};
use crate::fallback::{BackUp, BackUpConfig, Fallback, FallbackConfig, Wait};
use crate::monitor::{MonitorConfig, ProgressMonitor};
use crate::return_to_safe::{ReturnConfig, ReturnToSafe};
use crate::safe_points::{MemoryConfig, SafeMemory};
use crate::step_aside::{StepAside, StepAsideConfig};

/// A whole [`RecoveryChain`] as a parameter file writes it: the monitor, the memories and the
/// fallbacks in the order they are tried. Each behaviour's config fills the fields a file
/// leaves out with their defaults (with the `serde` feature), so a list of fallbacks names only
/// what it changes.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct RecoveryConfig {
    /// When a recovery starts (default: [`MonitorConfig::default`]).
    pub monitor: MonitorConfig,
    /// Where the safe points and unsafe spots are kept (default: [`MemoryConfig::default`]).
    pub memory: MemoryConfig,
    /// The fallbacks, tried in order (default: [`RecoveryConfig::standard`]'s).
    pub fallbacks: Vec<FallbackConfig>,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        Self::standard()
    }
}

impl RecoveryConfig {
    /// VERN-rs's chain: step aside (from any phenomenon, straight back too after a bump);
    /// return to the safe point nearest the goal (freezing and entrapment); the last way out
    /// of a trap where no safe point can be reached ([`StepAsideConfig::last_way_out`]); after
    /// a bump, back off ([`BackUpConfig::after_bump`]); back up; wait 2 s.
    pub fn standard() -> Self {
        Self {
            monitor: MonitorConfig::default(),
            memory: MemoryConfig::default(),
            fallbacks: vec![
                FallbackConfig::StepAside(StepAsideConfig::default()),
                FallbackConfig::ReturnToSafe(ReturnConfig::default()),
                FallbackConfig::StepAside(StepAsideConfig::last_way_out()),
                FallbackConfig::BackOff(BackUpConfig::after_bump()),
                FallbackConfig::BackUp(BackUpConfig::default()),
                FallbackConfig::Wait { seconds: 2.0 },
            ],
        }
    }

    /// The paper's recovery alone: its tests for freezing and entrapment
    /// ([`MonitorConfig::paper`]) and its return to the safe point nearest the goal
    /// ([`ReturnConfig::paper`]).
    pub fn paper() -> Self {
        Self {
            monitor: MonitorConfig::paper(),
            memory: MemoryConfig::default(),
            fallbacks: vec![FallbackConfig::ReturnToSafe(ReturnConfig::paper())],
        }
    }
}

/// Detects adverse phenomena while navigating, remembers safe and unsafe places, and recovers
/// through a list of fallbacks: each runs until it is done, or says it does not apply or failed,
/// and then the next one runs. Every command a fallback gives keeps within the request's
/// [`RecoveryRequest::speed_limit`], slowed along its own direction.
#[derive(Clone, Debug)]
pub struct RecoveryChain {
    monitor: ProgressMonitor,
    memory: SafeMemory,
    fallbacks: Vec<Fallback>,
    current: usize,
    active: bool,
    last_failure: Option<RecoveryFailure>,
}

impl RecoveryChain {
    /// A chain of `fallbacks`, tried in order.
    ///
    /// # Errors
    /// [`RecoveryError::EmptyChain`] with no fallback; config errors as the monitor's and the
    /// memory's `validate`.
    pub fn new(
        monitor: MonitorConfig,
        memory: MemoryConfig,
        fallbacks: Vec<Fallback>,
    ) -> Result<Self> {
        if fallbacks.is_empty() {
            return Err(RecoveryError::EmptyChain);
        }
        Ok(Self {
            monitor: ProgressMonitor::new(monitor)?,
            memory: SafeMemory::new(memory)?,
            fallbacks,
            current: 0,
            active: false,
            last_failure: None,
        })
    }

    /// The chain a config describes.
    ///
    /// # Errors
    /// As [`RecoveryChain::new`] and [`Fallback::from_config`].
    ///
    /// # Examples
    /// ```
    /// use vern_recovery::{RecoveryChain, RecoveryConfig};
    /// let paper = RecoveryChain::from_config(&RecoveryConfig::paper())?;
    /// assert_eq!(vern_core::RecoveryBehavior::name(&paper), "return_to_safe");
    /// # Ok::<(), vern_recovery::RecoveryError>(())
    /// ```
    pub fn from_config(config: &RecoveryConfig) -> Result<Self> {
        let fallbacks = config
            .fallbacks
            .iter()
            .map(Fallback::from_config)
            .collect::<Result<Vec<_>>>()?;
        Self::new(config.monitor, config.memory, fallbacks)
    }

    /// The standard chain, [`RecoveryConfig::standard`].
    ///
    /// # Examples
    /// ```
    /// use vern_core::RecoveryBehavior;
    /// let chain = vern_recovery::RecoveryChain::standard();
    /// assert_eq!(chain.name(), "step_aside");
    /// let _boxed: Box<dyn RecoveryBehavior> = Box::new(chain);
    /// ```
    pub fn standard() -> Self {
        // The defaults are valid (a unit test checks): built without the checks of `new`.
        Self {
            monitor: ProgressMonitor::from_valid(MonitorConfig::default()),
            memory: SafeMemory::from_valid(MemoryConfig::default()),
            fallbacks: vec![
                Fallback::StepAside(StepAside::from_valid(StepAsideConfig::default())),
                Fallback::ReturnToSafe(ReturnToSafe::from_valid(ReturnConfig::default())),
                Fallback::StepAside(StepAside::from_valid(StepAsideConfig::last_way_out())),
                Fallback::BackOff(BackUp::from_valid(BackUpConfig::after_bump())),
                Fallback::BackUp(BackUp::from_valid(BackUpConfig::default())),
                Fallback::Wait(Wait::from_valid(2.0)),
            ],
            current: 0,
            active: false,
            last_failure: None,
        }
    }

    /// The progress monitor.
    pub fn monitor(&self) -> &ProgressMonitor {
        &self.monitor
    }

    /// The safe and unsafe memories.
    pub fn memory(&self) -> &SafeMemory {
        &self.memory
    }

    /// The safe and unsafe memories, mutable (to seed or clear them).
    pub fn memory_mut(&mut self) -> &mut SafeMemory {
        &mut self.memory
    }

    /// `true` while a recovery is in progress.
    pub fn is_recovering(&self) -> bool {
        self.active
    }

    /// Feeds one navigation cycle. While no phenomenon holds, the pose may become a safe
    /// point; when one holds, the pose becomes an unsafe spot and the phenomenon is returned
    /// (the caller then runs [`RecoveryBehavior::step`] until it is done). Ignored while a
    /// recovery is in progress.
    pub fn observe(&mut self, obs: &Observation) -> Option<Phenomenon> {
        if self.active {
            return None;
        }
        match self.monitor.update(obs) {
            None => {
                self.memory.observe_safe(obs.pose);
                None
            }
            Some(p) => {
                self.memory.mark_unsafe(obs.pose.position());
                Some(p)
            }
        }
    }

    /// Draws the unsafe spots as `INFINITY` into the egocentric cost map of a robot at `pose`.
    pub fn draw_unsafe(&self, costmap: &mut Grid<f32>, pose: Pose2<Odom>) -> usize {
        self.memory.draw_unsafe(costmap, pose)
    }

    fn finish(&mut self) {
        for f in &mut self.fallbacks {
            f.reset();
        }
        self.current = 0;
        self.active = false;
        // The window that triggered the recovery must not trigger it again.
        self.monitor.reset();
    }
}

impl RecoveryBehavior for RecoveryChain {
    fn step(&mut self, req: &RecoveryRequest<'_>) -> vern_core::Result<RecoveryStep> {
        if !req.time.is_finite() {
            return Err(RecoveryError::NotFinite { what: "time" }.into());
        }
        if !req.pose.is_finite() {
            return Err(RecoveryError::NotFinite { what: "pose" }.into());
        }
        if !req.goal.is_finite() {
            return Err(RecoveryError::NotFinite { what: "goal" }.into());
        }
        if !self.active {
            self.active = true;
            self.current = 0;
            self.last_failure = None;
        }
        while self.current < self.fallbacks.len() {
            match self.fallbacks[self.current].step(req, &self.memory, self.last_failure)? {
                RecoveryStep::Command(t) => {
                    // The same limit as the planner's: slowed along its own direction.
                    let t = req
                        .speed_limit
                        .map_or(t, |l| l.apply(&req.body.footprint, t));
                    return Ok(RecoveryStep::Command(t));
                }
                RecoveryStep::Done => {
                    self.finish();
                    return Ok(RecoveryStep::Done);
                }
                RecoveryStep::NotApplicable => self.current += 1,
                RecoveryStep::Failed(f) => {
                    self.last_failure = Some(f);
                    self.current += 1;
                }
            }
        }
        let failure = self
            .last_failure
            .unwrap_or(RecoveryFailure::NoReachableSafePoint);
        self.finish();
        Ok(RecoveryStep::Failed(failure))
    }

    fn name(&self) -> &str {
        self.fallbacks
            .get(self.current)
            .map_or("recovery", Fallback::name)
    }

    fn reset(&mut self) {
        self.finish();
    }

    fn forget_places(&mut self) {
        self.finish();
        self.memory.clear();
    }

    fn observe(&mut self, obs: &Observation) -> Option<Phenomenon> {
        RecoveryChain::observe(self, obs)
    }

    fn unsafe_spots(&self) -> &[UnsafeSpot] {
        self.memory.unsafe_spots()
    }

    fn is_recovering(&self) -> bool {
        self.active
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::Twist2;

    #[test]
    fn standard_defaults_pass_validation() {
        let built = RecoveryChain::from_config(&RecoveryConfig::standard()).unwrap();
        let standard = RecoveryChain::standard();
        let names = |c: &RecoveryChain| c.fallbacks.iter().map(Fallback::name).collect::<Vec<_>>();
        assert_eq!(names(&built), names(&standard));
        assert_eq!(built.monitor().config(), standard.monitor().config());
        assert!(RecoveryChain::from_config(&RecoveryConfig::paper()).is_ok());
    }

    #[test]
    fn forgetting_places_clears_the_safe_points_and_unsafe_spots() {
        let mut chain = RecoveryChain::standard();
        // Walking 0.5 m/s along x for 3 s, then a collision: safe points behind, a spot here.
        for k in 0..=30 {
            let t = k as f64 * 0.1;
            chain.observe(&Observation {
                time: t,
                pose: Pose2::new(0.5 * t, 0.0, 0.0),
                command: Twist2::new(0.5, 0.0, 0.0),
                frozen: false,
                collided: k == 30,
            });
        }
        assert!(!RecoveryBehavior::unsafe_spots(&chain).is_empty());
        assert!(chain.memory().safe_point(0).is_some());
        chain.forget_places();
        assert!(RecoveryBehavior::unsafe_spots(&chain).is_empty());
        assert!(chain.memory().safe_point(0).is_none());
        assert!(!chain.is_recovering());
    }
}
