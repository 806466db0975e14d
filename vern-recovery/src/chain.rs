//! The recovery chain: the monitor, the memories and the fallbacks, tried in order. It
//! implements vern-core's [`RecoveryBehavior`], so a navigator holds it as
//! `Box<dyn RecoveryBehavior>` and another stack can swap it.

use vern_core::{
    Grid, Observation, Odom, Phenomenon, Point2, Pose2, RecoveryBehavior, RecoveryFailure,
    RecoveryRequest, RecoveryStep,
};

use crate::error::{RecoveryError, Result};
use crate::fallback::{BackUp, BackUpConfig, Fallback, Wait};
use crate::monitor::{MonitorConfig, ProgressMonitor};
use crate::return_to_safe::{ReturnConfig, ReturnToSafe};
use crate::safe_points::{MemoryConfig, SafeMemory};

/// Detects adverse phenomena while navigating, remembers safe and unsafe places, and recovers
/// through a list of fallbacks: each runs until it is done, or says it does not apply or failed,
/// and then the next one runs.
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

    /// The standard chain with default settings: return to safe (a bumped, frozen or
    /// entrapped robot steps aside first, and a bumped one goes no further); after a bump
    /// where no step aside is clear, back off ([`BackUpConfig::after_bump`]); otherwise, or
    /// where no safe point lies behind, back up, then wait 2 s.
    ///
    /// # Examples
    /// ```
    /// use vern_core::RecoveryBehavior;
    /// let chain = vern_recovery::RecoveryChain::standard();
    /// assert_eq!(chain.name(), "return_to_safe");
    /// let _boxed: Box<dyn RecoveryBehavior> = Box::new(chain);
    /// ```
    pub fn standard() -> Self {
        // The defaults are valid (a unit test checks): built without the checks of `new`.
        Self {
            monitor: ProgressMonitor::from_valid(MonitorConfig::default()),
            memory: SafeMemory::from_valid(MemoryConfig::default()),
            fallbacks: vec![
                Fallback::ReturnToSafe(ReturnToSafe::from_valid(ReturnConfig::default())),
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
            match self.fallbacks[self.current].step(req, &self.memory)? {
                RecoveryStep::Command(t) => return Ok(RecoveryStep::Command(t)),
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

    fn unsafe_spots_into(&self, out: &mut Vec<(Point2<Odom>, f64)>) {
        out.clear();
        out.extend(self.memory.unsafe_spots());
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
        assert!(MonitorConfig::default().validate().is_ok());
        assert!(MemoryConfig::default().validate().is_ok());
        assert!(ReturnConfig::default().validate().is_ok());
        assert!(BackUp::new(BackUpConfig::default()).is_ok());
        assert!(BackUp::new(BackUpConfig::after_bump()).is_ok());
        assert!(Wait::new(2.0).is_ok());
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
        let mut spots = Vec::new();
        RecoveryBehavior::unsafe_spots_into(&chain, &mut spots);
        assert!(!spots.is_empty());
        assert!(chain.memory().safe_point(0).is_some());
        chain.forget_places();
        RecoveryBehavior::unsafe_spots_into(&chain, &mut spots);
        assert!(spots.is_empty());
        assert!(chain.memory().safe_point(0).is_none());
        assert!(!chain.is_recovering());
    }
}
