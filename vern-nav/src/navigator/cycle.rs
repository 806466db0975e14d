//! One control cycle, in the order of [`Navigator`]'s docs: check the input, sense,
//! perceive, map, then recover or plan, and watch.

use vern_core::{
    Observation, Odom, Phenomenon, Plan, PlanRequest, Point2, RecoveryRequest, RecoveryStep,
    SpeedLimit, TileClassification, Twist2,
};
use vern_costmap::{FrameInput, UnsafeSpot, draw_unsafe_spots};

use super::{
    CameraInput, Confidence, FrameDrop, Navigator, NavigatorError, PlanOn, SensorFrame, Status,
    StepOutput,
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
        self.dropped = None;
        let mut out = self.cycle(frame, goal)?;
        out.dropped = self.dropped;
        out.clock_stalled = self.clock_stalled;
        self.stats.dropped_frames += usize::from(self.dropped.is_some());
        self.stats.stalled_cycles += usize::from(self.clock_stalled);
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
        self.map(frame, classified)?;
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
        self.clock_stalled = self.last_time == Some(frame.time);
        self.last_time = Some(frame.time);
        Ok(())
    }

    /// The cloud into the lidar slices, with the blind zone's memory.
    fn sense(&mut self, frame: &SensorFrame<'_>) -> Result<(), NavigatorError> {
        self.last_slice = self.slicer.slice(frame.cloud, &mut self.slices)?;
        self.stats.skipped_points += self.last_slice.non_finite;
        if let Some(m) = &mut self.blind_zone {
            m.apply(&mut self.slices, frame.pose, frame.time);
        }
        Ok(())
    }

    /// Classifies the frame's image when its period has passed, or takes handed-in tiles.
    /// Returns whether this cycle has fresh tiles; a frame that cannot be used is dropped
    /// (`self.dropped` says why) and the cycle goes on without it.
    fn perceive(&mut self, frame: &SensorFrame<'_>) -> Result<bool, NavigatorError> {
        let expected = self.config.tiles.len();
        match frame.camera {
            CameraInput::None => Ok(false),
            CameraInput::Tiles(tiles) => {
                if tiles.len() != expected {
                    self.dropped = Some(FrameDrop::TileCount {
                        expected,
                        got: tiles.len(),
                    });
                    return Ok(false);
                }
                self.tiles.clear();
                self.tiles.extend_from_slice(tiles);
                self.mark_classified(frame.time);
                Ok(true)
            }
            CameraInput::Image(image) => {
                let due = self
                    .last_classified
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
                    self.dropped = Some(FrameDrop::SizeMismatch {
                        width: w,
                        height: h,
                        expected_width: k.width,
                        expected_height: k.height,
                    });
                    return Ok(false);
                }
                if let Err(e) = classifier.classify_into(image, self.config.tiles, &mut self.tiles)
                {
                    // The classifier may have left its output half written.
                    self.have_tiles = false;
                    self.dropped = Some(FrameDrop::Classifier);
                    self.dropped_error = Some(e);
                    return Ok(false);
                }
                if self.tiles.len() != expected {
                    self.have_tiles = false;
                    self.dropped = Some(FrameDrop::TileCount {
                        expected,
                        got: self.tiles.len(),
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
            for t in &mut self.tiles {
                if let Ok(paper) = TileClassification::from_distance(t.class, t.distance, alpha) {
                    *t = paper;
                }
            }
        }
        self.have_tiles = true;
        self.last_classified = Some(time);
        self.stats.classifications += 1;
    }

    /// `C_VA` with the solids and the recovery's unsafe spots (and `C_low` with them, for the
    /// DWA baseline).
    fn map(&mut self, frame: &SensorFrame<'_>, classified: bool) -> Result<(), NavigatorError> {
        // A spot the robot's body still overlaps (it froze or was caught there a moment ago)
        // is not drawn: drawn, it would make every motion lethal, and the robot could never
        // leave it. Once the robot is out, the spot is lethal again.
        let here = frame.pose.position();
        let body = self.config.body.reach();
        self.recovery_spots.clear();
        if let Some(r) = &self.recovery {
            self.recovery_spots.extend(
                r.unsafe_spots()
                    .iter()
                    .filter(|s| s.at.distance(here) > s.radius + body),
            );
        }
        self.solids
            .update(frame.cloud, frame.rings, frame.pose, frame.time)?;
        if let Some(b) = self.config.bumps {
            if frame.collided {
                self.remember_bump(frame, b.radius, b.capacity);
            }
            self.bumped.retain(|(_, t)| frame.time - t < b.fade);
        }
        self.lethal_spots.clear();
        self.lethal_spots.extend_from_slice(self.solids.spots());
        self.lethal_spots
            .extend(self.bumped.iter().map(|&(spot, _)| spot));
        let fresh = classified || self.costmap.memory().is_none();
        let tiles = (self.have_tiles && fresh).then_some(self.tiles.as_slice());
        self.costmap.update(&FrameInput {
            slices: &self.slices,
            tiles,
            pose: frame.pose,
            time: frame.time,
            unsafe_spots: &self.lethal_spots,
        })?;
        if let Some(h) = &mut self.hidden {
            let w = self.config.vegetation.weights;
            let (va, unclassified) = self.costmap.costmap_mut_and_unclassified();
            h.apply(
                &self.slices.low,
                &self.slices.mid,
                va,
                w.lethal_threshold(),
                w.pliable_max_cost(),
                unclassified,
            );
        }
        // The recovery's own spots last, keeping the map without them for the recovery.
        if !self.recovery_spots.is_empty() {
            self.without_recovery_spots
                .data_mut()
                .copy_from_slice(self.costmap.costmap().data());
            self.costmap
                .draw_unsafe_spots(frame.pose, &self.recovery_spots);
        }
        if self.config.plan_on == PlanOn::LidarLow {
            self.low_with_spots
                .data_mut()
                .copy_from_slice(self.slices.low.data());
            draw_unsafe_spots(&mut self.low_with_spots, frame.pose, &self.lethal_spots);
            draw_unsafe_spots(&mut self.low_with_spots, frame.pose, &self.recovery_spots);
        }
        Ok(())
    }

    /// Plans over the planner's map towards the guide path's carrot (or the goal).
    fn plan(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
        lethal_threshold: f32,
    ) -> Result<(Twist2, Status), NavigatorError> {
        let (costmap, regions) = match self.config.plan_on {
            PlanOn::Vegetation => (self.costmap.costmap(), self.costmap.regions()),
            PlanOn::LidarLow => (&self.low_with_spots, &[][..]),
        };
        let target = match &mut self.carrot {
            Some(c) => c.target(costmap, lethal_threshold, frame.pose, goal, frame.time),
            None => goal,
        };
        let limit = self.speed_limit();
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
            speed_limit: limit.as_ref(),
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

    /// The hidden ground's limit for this cycle (`None` without the layer or nothing hidden).
    /// It bounds the command, not the speed the body makes: grass that holds the body below
    /// its command may let go of it at any step, and a body told more than the limit then
    /// meets what the grass hid faster than the limit.
    pub(super) fn speed_limit(&self) -> Option<SpeedLimit> {
        self.hidden.as_ref()?.speed_limit()
    }

    /// Remembers a solid just beyond the body's edge in the direction it was walking (the
    /// last command; straight ahead when that was standing still).
    fn remember_bump(&mut self, frame: &SensorFrame<'_>, radius: f64, capacity: usize) {
        let c = self.last_command;
        let v = c.vx.hypot(c.vy);
        let (ux, uy) = if v > 1e-6 {
            (c.vx / v, c.vy / v)
        } else {
            (1.0, 0.0)
        };
        let (half_length, half_width) = self.config.body.half_extents();
        let along = half_length * ux.abs() + half_width * uy.abs();
        let d = along + radius;
        let at = frame
            .pose
            .costmap_to_frame()
            .apply(Point2::new(d * ux, d * uy));
        if self.bumped.len() >= capacity {
            self.bumped.remove(0);
        }
        self.bumped.push((UnsafeSpot { at, radius }, frame.time));
        self.stats.bumps += 1;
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
        let limit = self.speed_limit();
        let Some(r) = &mut self.recovery else {
            self.recovering = None;
            return Ok(None);
        };
        let step = r.step(&RecoveryRequest {
            time: frame.time,
            pose: frame.pose,
            goal,
            costmap: self.costmap.costmap(),
            body: self.config.body,
            without_own_spots: (!self.recovery_spots.is_empty())
                .then_some(&self.without_recovery_spots),
            traversable_below: lethal_threshold,
            phenomenon,
            speed_limit: limit.as_ref(),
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
