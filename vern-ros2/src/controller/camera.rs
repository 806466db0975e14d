//! The camera's intrinsics, latched: the first valid ones are kept, and others replace them
//! only once they have held for a while and match the images arriving.

use vern_nav::vern_costmap::PinholeIntrinsics;

/// What became of one `camera_info`'s intrinsics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Offer {
    /// The first: latched.
    First,
    /// The latched ones, within the tolerance.
    Same,
    /// Others, not (yet) taken: they have not held for the settle time, or the images
    /// arriving are not their size.
    Kept,
    /// Others that held and match the images: they replace the latched ones.
    Replace,
}

#[derive(Clone, Copy, Debug)]
struct Candidate {
    intrinsics: PinholeIntrinsics,
    since: f64,
}

/// The latched intrinsics and a candidate to replace them.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct CameraLatch {
    latched: Option<PinholeIntrinsics>,
    candidate: Option<Candidate>,
}

/// `a` and `b` describe the same camera: the same image size, and focal lengths and
/// principal points within `tolerance` of `a`'s focal length.
fn same(a: &PinholeIntrinsics, b: &PinholeIntrinsics, tolerance: f64) -> bool {
    let scale = tolerance * a.fx.abs().max(a.fy.abs());
    a.width == b.width
        && a.height == b.height
        && [(a.fx, b.fx), (a.fy, b.fy), (a.cx, b.cx), (a.cy, b.cy)]
            .iter()
            .all(|(x, y)| (x - y).abs() <= scale)
}

impl CameraLatch {
    /// The latched intrinsics, once some came.
    pub(crate) fn latched(&self) -> Option<&PinholeIntrinsics> {
        self.latched.as_ref()
    }

    /// Intrinsics `k` arrived at `now`; `image` is the size of the last image that came.
    /// [`Offer::First`] and [`Offer::Replace`] want the caller to apply `k` and then
    /// [`CameraLatch::latch`] it.
    pub(crate) fn offer(
        &mut self,
        k: &PinholeIntrinsics,
        now: f64,
        tolerance: f64,
        settle_s: f64,
        image: Option<(u32, u32)>,
    ) -> Offer {
        let Some(latched) = &self.latched else {
            return Offer::First;
        };
        if same(latched, k, tolerance) {
            self.candidate = None;
            return Offer::Same;
        }
        match &self.candidate {
            Some(c) if same(&c.intrinsics, k, tolerance) => {
                let settled = now - c.since >= settle_s;
                let matches = image == Some((k.width, k.height));
                if settled && matches {
                    Offer::Replace
                } else {
                    Offer::Kept
                }
            }
            _ => {
                self.candidate = Some(Candidate {
                    intrinsics: *k,
                    since: now,
                });
                Offer::Kept
            }
        }
    }

    /// `k` is now the camera's.
    pub(crate) fn latch(&mut self, k: PinholeIntrinsics) {
        self.latched = Some(k);
        self.candidate = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k(fx: f64) -> PinholeIntrinsics {
        PinholeIntrinsics {
            fx,
            fy: fx,
            cx: 80.0,
            cy: 60.0,
            width: 160,
            height: 120,
        }
    }

    #[test]
    fn alternating_intrinsics_never_replace_the_latched_ones() {
        let mut latch = CameraLatch::default();
        assert_eq!(latch.offer(&k(80.0), 0.0, 0.005, 2.0, None), Offer::First);
        latch.latch(k(80.0));
        for i in 1..100 {
            let t = f64::from(i) * 0.5;
            let fx = if i % 2 == 0 { 80.0 } else { 84.0 };
            let offer = latch.offer(&k(fx), t, 0.005, 2.0, Some((160, 120)));
            assert!(matches!(offer, Offer::Same | Offer::Kept), "{offer:?}");
        }
        // Jitter within the tolerance is the same camera.
        assert_eq!(
            latch.offer(&k(80.3), 60.0, 0.005, 2.0, Some((160, 120))),
            Offer::Same
        );
    }

    #[test]
    fn intrinsics_that_hold_and_match_the_images_replace_them() {
        let mut latch = CameraLatch::default();
        latch.latch(k(80.0));
        let new = PinholeIntrinsics {
            width: 320,
            height: 240,
            ..k(160.0)
        };
        // Held, but the images are still the old size: kept.
        for i in 0..6 {
            let offer = latch.offer(&new, f64::from(i) * 0.5, 0.005, 2.0, Some((160, 120)));
            assert_eq!(offer, Offer::Kept);
        }
        assert_eq!(
            latch.offer(&new, 3.0, 0.005, 2.0, Some((320, 240))),
            Offer::Replace
        );
        latch.latch(new);
        assert_eq!(latch.latched(), Some(&new));
    }
}
