//! The dynamic window `V_d` (Fox, Burgard and Thrun 1997, Sec. 4.1): the velocities reachable
//! within one control period from the current one under the acceleration limits, intersected
//! with the (possibly cautious) velocity space `V_s`, and the samples drawn from it.

use vern_core::Twist2;

use crate::config::{DwaConfig, Form, Sampling};

/// A closed interval `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
}

impl Interval {
    /// `true` when `x` lies in the interval, with a tolerance of `1e-9`.
    pub fn contains(&self, x: f64) -> bool {
        x >= self.lo - 1e-9 && x <= self.hi + 1e-9
    }

    /// `V_s ∩ V_d` along one axis: `[max(s_lo, c - a), min(s_hi, c + a)]`. When the space is
    /// out of reach (a cautious limit below the current speed), the reachable value nearest to
    /// it: the robot slows down as hard as it may.
    fn window(space: Interval, current: f64, reach: f64) -> Interval {
        let lo = space.lo.max(current - reach);
        let hi = space.hi.min(current + reach);
        if lo <= hi {
            Interval { lo, hi }
        } else if current - reach > space.hi {
            let v = current - reach;
            Interval { lo: v, hi: v }
        } else {
            let v = current + reach;
            Interval { lo: v, hi: v }
        }
    }
}

/// The window of one cycle along each axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicWindow {
    /// Forward speed, m/s.
    pub v: Interval,
    /// Yaw rate, rad/s.
    pub w: Interval,
    /// Sideways speed, m/s (`[0, 0]` in the unicycle form).
    pub vy: Interval,
}

impl DynamicWindow {
    /// The window for a robot at `current`, with the velocity space scaled by `scale` (cautious
    /// navigation: `V_s = scale * V_s`).
    ///
    /// # Examples
    /// ```
    /// use vern_planner::{DwaConfig, DynamicWindow};
    /// let cfg = DwaConfig::default(); // acc_v 1 m/s^2, control period 0.1 s
    /// let w = DynamicWindow::new(&cfg, vern_core::Twist2::unicycle(0.5, 0.0), 1.0);
    /// assert!((w.v.lo - 0.4).abs() < 1e-12 && (w.v.hi - 0.6).abs() < 1e-12);
    /// ```
    pub fn new(cfg: &DwaConfig, current: Twist2, scale: f64) -> Self {
        let t = cfg.control_period;
        let v_space = Interval {
            lo: cfg.v_min * scale,
            hi: cfg.v_max * scale,
        };
        let w_space = Interval {
            lo: -cfg.w_max * scale,
            hi: cfg.w_max * scale,
        };
        let vy = match cfg.form {
            Form::Unicycle => Interval { lo: 0.0, hi: 0.0 },
            Form::Holonomic => {
                let s = Interval {
                    lo: -cfg.vy_max * scale,
                    hi: cfg.vy_max * scale,
                };
                Interval::window(s, current.vy, cfg.acc_vy * t)
            }
        };
        Self {
            v: Interval::window(v_space, current.vx, cfg.acc_v * t),
            w: Interval::window(w_space, current.wz, cfg.acc_w * t),
            vy,
        }
    }

    /// Writes the window's samples into `out` (cleared first), v-major, then w, then vy.
    pub fn samples(&self, cfg: &DwaConfig, out: &mut Vec<Twist2>) {
        out.clear();
        let holo = cfg.form == Form::Holonomic;
        let (nv, nw, nvy) = (
            self.count(cfg, 0, self.v),
            self.count(cfg, 1, self.w),
            if holo { self.count(cfg, 2, self.vy) } else { 1 },
        );
        for i in 0..nv {
            let v = self.value(cfg, 0, self.v, i, nv);
            for j in 0..nw {
                let w = self.value(cfg, 1, self.w, j, nw);
                for k in 0..nvy {
                    let vy = if holo {
                        self.value(cfg, 2, self.vy, k, nvy)
                    } else {
                        0.0
                    };
                    out.push(Twist2::new(v, vy, w));
                }
            }
        }
    }

    /// Samples along axis `axis` (0 v, 1 w, 2 vy).
    fn count(&self, cfg: &DwaConfig, axis: usize, range: Interval) -> usize {
        match cfg.sampling {
            Sampling::Count { v, w, vy } => [v, w, vy][axis],
            Sampling::Resolution { v, w, vy } => {
                let step = [v, w, vy][axis];
                // numpy.arange(lo, hi, step): ceil((hi - lo) / step) values; a window of one
                // value (hi == lo) still gives that value.
                ((range.hi - range.lo) / step).ceil().max(1.0) as usize
            }
        }
    }

    fn value(&self, cfg: &DwaConfig, axis: usize, range: Interval, i: usize, n: usize) -> f64 {
        match cfg.sampling {
            Sampling::Count { .. } => {
                if n == 1 {
                    0.5 * (range.lo + range.hi)
                } else {
                    range.lo + (range.hi - range.lo) * i as f64 / (n - 1) as f64
                }
            }
            Sampling::Resolution { v, w, vy } => range.lo + i as f64 * [v, w, vy][axis],
        }
    }
}
