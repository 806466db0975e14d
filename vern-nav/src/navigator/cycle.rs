//! One control cycle, in the order of [`Navigator`]'s docs: check the input, sense,
//! perceive, map, then recover or plan, and watch.

use vern_core::{
    Observation, Odom, Phenomenon, Plan, PlanRequest, Point2, RecoveryRequest, RecoveryStep,
    TileClassification, Twist2,
};
use vern_costmap::StackInput;

use super::experience::{BodyNow, SeenFrame};

use super::{
    CameraInput, Confidence, FrameDrop, Navigator, NavigatorError, SensorFrame, Status, StepOutput,
};

/// An image of `image` px shows what the intrinsics' `camera` px show, at some scale: its
/// width is the camera's aspect ratio times its height, to within a pixel of rounding.
fn same_aspect(image: (u32, u32), camera: (u32, u32)) -> bool {
    let (w, h) = (image.0 as f64, image.1 as f64);
    let (cw, ch) = (camera.0 as f64, camera.1 as f64);
    (w - h * cw / ch).abs() <= 1.0 && (h - w * ch / cw).abs() <= 1.0
}

/// A command within this factor of the speed limit counts as held at it.
const AT_LIMIT: f64 = 1.001;

impl Navigator {
    /// Runs one control cycle towards `goal` (odom).
    ///
    /// A camera frame that cannot be used (an image whose aspect ratio is not the camera's, one
    /// the classifier refuses, tiles that do not match the grid) does not cost the cycle: it
    /// runs on the lidar and the class memory, and [`StepOutput::dropped`] says why.
    ///
    /// # Errors
    /// [`NavigatorError::BadInput`] for a non-finite pose, velocity, time or goal, or a time
    /// earlier than the last cycle's: input that makes any command unsafe. The parts' errors
    /// for a failure of their own (a planner or recovery behaviour that fails).
    pub fn step(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
    ) -> Result<StepOutput, NavigatorError> {
        self.notes.dropped = None;
        let mut out = self.cycle(frame, goal)?;
        out.dropped = self.notes.dropped;
        out.clock_stalled = self.notes.clock_stalled;
        self.stats.dropped_frames += usize::from(self.notes.dropped.is_some());
        self.stats.stalled_cycles += usize::from(self.notes.clock_stalled);
        self.last_command = out.command;
        Ok(out)
    }

    fn cycle(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
    ) -> Result<StepOutput, NavigatorError> {
        self.check_input(frame, goal)?;
        self.stats.cycles += 1;
        if frame.pose.position().distance(goal) <= self.config.goal_tolerance {
            if self.recovering.take().is_some()
                && let Some(r) = &mut self.recovery
            {
                r.reset();
            }
            return Ok(StepOutput::stop(Status::Reached, false));
        }
        self.sense(frame)?;
        let classified = self.perceive(frame)?;
        let bumped = self.map(frame, classified)?;
        self.learn(frame, classified, bumped);
        // Grass costs less than this and bushes and trees at least this, whatever the
        // confidence: the planner, the guide path and the recovery all judge by it.
        let lethal_threshold = self.config.vegetation.weights.lethal_threshold();

        // A recovery in progress drives.
        if let Some(phenomenon) = self.recovering {
            match self.recover(frame, goal, phenomenon, lethal_threshold)? {
                Some(out) => return Ok(StepOutput { classified, ..out }),
                None => self.planner.reset(),
            }
        }
        let (command, status) = self.plan(frame, goal, lethal_threshold)?;

        // Watch for adverse phenomena; one that holds starts a recovery now.
        if let Some(r) = &mut self.recovery {
            let obs = Observation {
                time: frame.time,
                pose: frame.pose,
                command,
                frozen: status == Status::Frozen,
                collided: frame.collided,
            };
            if let Some(phenomenon) = r.observe(&obs) {
                self.recovering = Some(phenomenon);
                self.stats.recoveries += 1;
                if let Some(out) = self.recover(frame, goal, phenomenon, lethal_threshold)? {
                    return Ok(StepOutput { classified, ..out });
                }
            }
        }
        Ok(StepOutput {
            command,
            status,
            classified,
            dropped: None,
            clock_stalled: false,
        })
    }

    /// Refuses input that makes any command unsafe, and keeps the time.
    fn check_input(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
    ) -> Result<(), NavigatorError> {
        if !frame.pose.is_finite() {
            return Err(NavigatorError::BadInput("pose is not finite"));
        }
        if !frame.velocity.is_finite() {
            return Err(NavigatorError::BadInput("velocity is not finite"));
        }
        if !frame.time.is_finite() {
            return Err(NavigatorError::BadInput("time is not finite"));
        }
        if !goal.is_finite() {
            return Err(NavigatorError::BadInput("goal is not finite"));
        }
        if self.last_time.is_some_and(|t| frame.time < t) {
            return Err(NavigatorError::BadInput("time went backwards"));
        }
        self.notes.clock_stalled = self.last_time == Some(frame.time);
        self.last_time = Some(frame.time);
        Ok(())
    }

    /// The cloud into the lidar slices, with the blind zone's memory.
    fn sense(&mut self, frame: &SensorFrame<'_>) -> Result<(), NavigatorError> {
        let sliced = self.stack.sense(frame.cloud, frame.pose, frame.time)?;
        self.stats.skipped_points += sliced.non_finite;
        Ok(())
    }

    /// Classifies the frame's image when its period has passed, or takes handed-in tiles.
    /// Returns whether this cycle has fresh tiles; a frame that cannot be used is dropped
    /// (`self.notes.dropped` says why) and the cycle goes on without it.
    fn perceive(&mut self, frame: &SensorFrame<'_>) -> Result<bool, NavigatorError> {
        let expected = self.config.tiles.len();
        match frame.camera {
            CameraInput::None => Ok(false),
            CameraInput::Tiles(tiles) => {
                if tiles.len() != expected {
                    self.notes.dropped = Some(FrameDrop::TileCount {
                        expected,
                        got: tiles.len(),
                    });
                    return Ok(false);
                }
                self.perception.tiles.clear();
                self.perception.tiles.extend_from_slice(tiles);
                self.mark_classified(frame.time);
                Ok(true)
            }
            CameraInput::Image(image) => {
                let due = self
                    .perception
                    .classified_at
                    .is_none_or(|t| frame.time - t >= self.config.classify_period);
                let Some(classifier) = &mut self.classifier else {
                    return Ok(false);
                };
                if !due {
                    return Ok(false);
                }
                let k = self.config.camera.intrinsics();
                let (w, h) = (image.width(), image.height());
                if !same_aspect((w, h), (k.width, k.height)) {
                    self.notes.dropped = Some(FrameDrop::SizeMismatch {
                        width: w,
                        height: h,
                        expected_width: k.width,
                        expected_height: k.height,
                    });
                    return Ok(false);
                }
                if let Err(e) =
                    classifier.classify_into(image, self.config.tiles, &mut self.perception.tiles)
                {
                    // The classifier may have left its output half written.
                    self.perception.valid = false;
                    self.notes.dropped = Some(FrameDrop::Classifier);
                    self.perception.refused = Some(e);
                    return Ok(false);
                }
                if self.perception.tiles.len() != expected {
                    self.perception.valid = false;
                    self.notes.dropped = Some(FrameDrop::TileCount {
                        expected,
                        got: self.perception.tiles.len(),
                    });
                    return Ok(false);
                }
                self.mark_classified(frame.time);
                Ok(true)
            }
        }
    }

    fn mark_classified(&mut self, time: f64) {
        // The paper's confidence is recomputed from each tile's distance, whoever classified it.
        if let Confidence::Distance { alpha } = self.config.confidence {
            for t in &mut self.perception.tiles {
                if let Ok(paper) = TileClassification::from_distance(t.class, t.distance, alpha) {
                    *t = paper;
                }
            }
        }
        self.perception.valid = true;
        self.perception.classified_at = Some(time);
        self.stats.classifications += 1;
    }

    /// The stack's layers above the slices: solids, bumps, `C_VA` from the tiles, hidden
    /// ground and the recovery's unsafe spots.
    fn map(&mut self, frame: &SensorFrame<'_>, classified: bool) -> Result<bool, NavigatorError> {
        let fresh = classified || self.stack.vegetation().memory().is_none();
        let tiles = (self.perception.valid && fresh).then_some(self.perception.tiles.as_slice());
        let keep_out = self.recovery.as_ref().map_or(&[][..], |r| r.unsafe_spots());
        let bumped = self.stack.update(&StackInput {
            cloud: frame.cloud,
            rings: frame.rings,
            pose: frame.pose,
            time: frame.time,
            tiles,
            bump: frame.collided.then_some(self.last_command),
            keep_out,
        })?;
        self.stats.bumps += usize::from(bumped);
        Ok(bumped)
    }

    /// Experience: this cycle's fresh tiles wait for the body, the body labels the tiles
    /// whose ground it met, and the classifier adapts when its period has passed.
    fn learn(&mut self, frame: &SensorFrame<'_>, classified: bool, bumped: bool) {
        let Some(exp) = &mut self.experience else {
            return;
        };
        let footprints = self.stack.vegetation().footprints();
        let geometry = &self.config.grid;
        if classified
            && matches!(frame.camera, CameraInput::Image(_))
            && let Some(features) = self.classifier.as_ref().and_then(|c| c.features())
        {
            exp.seen(&SeenFrame {
                features,
                called: &self.perception.tiles,
                footprints,
                slices: self.stack.slices(),
                bands: &self.config.slices,
                cloud: frame.cloud,
                geometry,
                pose: frame.pose,
                time: frame.time,
            });
        }
        let body = BodyNow {
            pose: frame.pose,
            time: frame.time,
            command: self.last_command,
            velocity: frame.velocity,
            caught: self.recovering == Some(Phenomenon::Entrapment),
            collided: frame.collided,
            bump: bumped
                .then(|| self.stack.bumped().last().map(|&(spot, _)| spot))
                .flatten(),
            trunks: self.stack.solids().vertical_spots(),
            solids: self.stack.solids().spots(),
            bumps: self.stack.bumped(),
            footprints,
        };
        exp.observe(&body, geometry);
        if exp.due(frame.time)
            && let Some(c) = &mut self.classifier
        {
            let (refs, held) = exp.selection();
            let ok = c.adapt(&refs, &held).unwrap_or(false);
            exp.mark_adapted(frame.time, ok);
        }
    }

    /// Plans over the planner's map towards the guide path's carrot (or the goal).
    fn plan(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
        lethal_threshold: f32,
    ) -> Result<(Twist2, Status), NavigatorError> {
        let (costmap, regions) = self.stack.planning_map();
        // Along a followed path, the guide heads for the path's carrot instead of the goal.
        let lookahead = self.path_lookahead();
        let goal = match &mut self.followed {
            Some(p) => p.carrot(frame.pose.position(), lookahead),
            None => goal,
        };
        let target = match &mut self.carrot {
            Some(c) => c.target(
                costmap,
                lethal_threshold,
                Some(self.stack.distance()),
                frame.pose,
                goal,
                frame.time,
            ),
            None => goal,
        };
        let limit = self.stack.speed_limit();
        let plan = self.planner.plan(&PlanRequest {
            costmap,
            lethal_threshold,
            goal: frame.pose.frame_to_costmap().apply(target),
            velocity: if self.config.window_from_command {
                self.last_command
            } else {
                frame.velocity
            },
            regions,
            path: self.carrot.as_ref().map_or(&[], |c| c.path()),
            speed_limit: limit,
            distance: Some(self.stack.distance()),
        })?;
        Ok(match plan {
            Plan::Move(cmd) => {
                // A command the limit would slow by a hair more runs at the limit.
                let held = limit.is_some_and(|l| {
                    l.factor(&self.config.body.footprint, cmd.twist.scaled(AT_LIMIT)) < 1.0
                });
                if held {
                    self.stats.hidden_slowed += 1;
                    let top = self.config.planner.v_max.max(self.config.planner.vy_max);
                    let k = (cmd.twist.speed() / top).clamp(f64::MIN_POSITIVE, 1.0);
                    (cmd.twist, Status::Cautious(cmd.scale.min(1.0) * k))
                } else if cmd.scale < 1.0 {
                    (cmd.twist, Status::Cautious(cmd.scale))
                } else {
                    (cmd.twist, Status::Moving)
                }
            }
            Plan::Frozen(_) => {
                self.stats.frozen_cycles += 1;
                (Twist2::ZERO, Status::Frozen)
            }
        })
    }

    /// Runs one recovery step. `Some` is this cycle's output; `None` means the recovery is
    /// done and planning resumes this cycle.
    fn recover(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
        phenomenon: Phenomenon,
        lethal_threshold: f32,
    ) -> Result<Option<StepOutput>, NavigatorError> {
        let limit = self.stack.speed_limit();
        let Some(r) = &mut self.recovery else {
            self.recovering = None;
            return Ok(None);
        };
        let step = r.step(&RecoveryRequest {
            time: frame.time,
            pose: frame.pose,
            goal,
            costmap: self.stack.planning_map().0,
            body: self.config.body,
            without_own_spots: self.stack.without_keep_out(),
            traversable_below: lethal_threshold,
            phenomenon,
            speed_limit: limit,
            distance: Some(self.stack.distance()),
        })?;
        Ok(match step {
            RecoveryStep::Command(twist) => Some(StepOutput {
                command: twist,
                ..StepOutput::stop(Status::Recovering(phenomenon), false)
            }),
            RecoveryStep::Done | RecoveryStep::NotApplicable => {
                self.recovering = None;
                None
            }
            RecoveryStep::Failed(f) => {
                self.recovering = None;
                self.stats.failed_recoveries += 1;
                Some(StepOutput::stop(Status::Failed(f), false))
            }
        })
    }
}
