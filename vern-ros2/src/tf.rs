//! A transform buffer for `/tf` and `/tf_static`, as tf2 keeps one: a tree of frames, each
//! with one parent, holding a frame's static transform or its dynamic ones over the last
//! `cache_s` seconds, and lookups between any two frames of a tree at a time.
//!
//! Transforms follow `geometry_msgs/TransformStamped`: each places a child frame in its
//! parent, so [`TfBuffer::lookup`]`(target, source, at)` returns the isometry taking a point
//! given in `source` to `target`. Between two stored stamps a dynamic transform is
//! interpolated (the translation linearly, the rotation by slerp); a time at most
//! `tolerance_s` outside them takes the nearest one, and a time further out is an
//! [`TfError::Extrapolation`], never a guess. Every transform is checked before it is kept,
//! and the buffer is bounded in frames and in samples a frame.
//!
//! # Examples
//! ```
//! use nalgebra::{Isometry3, Point3, Vector3};
//! use vern_ros2::tf::TfBuffer;
//!
//! let mut tf = TfBuffer::new(10.0, 0.1);
//! // The lidar 0.9 m above the body's origin, static.
//! tf.insert("base_link", "lidar", Isometry3::translation(0.0, 0.0, 0.9), None)?;
//! // The body moving along odom's x at 1 m/s.
//! tf.insert("odom", "base_link", Isometry3::translation(0.0, 0.0, 0.0), Some(100.0))?;
//! tf.insert("odom", "base_link", Isometry3::translation(1.0, 0.0, 0.0), Some(101.0))?;
//! let t = tf.lookup("odom", "lidar", Some(100.5))?;
//! let p = t * Point3::origin();
//! assert!((p.coords - Vector3::new(0.5, 0.0, 0.9)).norm() < 1e-12);
//! // 2 s after the newest stamp is not known.
//! assert!(tf.lookup("odom", "lidar", Some(103.0)).is_err());
//! # Ok::<(), vern_ros2::tf::TfError>(())
//! ```

use std::collections::{HashMap, VecDeque};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::msg::TransformStamped;

/// The most frames a buffer holds; a transform naming a new frame beyond it is refused.
pub const MAX_FRAMES: usize = 1024;
/// The most bytes of a frame name.
pub const MAX_FRAME_NAME: usize = 256;
/// The most dynamic samples kept a frame (10 s at 400 Hz); older ones go first.
pub const MAX_SAMPLES: usize = 4096;
/// The longest chain of parents followed from a frame to its tree's root.
pub const MAX_DEPTH: usize = 64;
/// How far a rotation's quaternion norm may be from 1 before it is refused (it is then
/// normalised): rounding from single precision stays far inside.
const QUATERNION_TOLERANCE: f64 = 1e-3;

/// Why a transform was not kept, or a lookup failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TfError {
    /// A frame name that is empty (after a leading `/`) or longer than [`MAX_FRAME_NAME`].
    #[error("frame name {0:?} is empty or longer than {MAX_FRAME_NAME} bytes")]
    BadFrameName(String),
    /// A transform from a frame to itself.
    #[error("transform from `{0}` to itself")]
    SelfTransform(String),
    /// A translation or rotation that is not finite, or a rotation whose quaternion is not of
    /// unit norm.
    #[error("transform {parent} -> {child}: {why}")]
    BadTransform {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// What is wrong.
        why: &'static str,
    },
    /// A dynamic transform without a stamp.
    #[error("transform {parent} -> {child} on /tf has no stamp (only /tf_static's need none)")]
    NoStamp {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
    },
    /// A dynamic transform older than the newest of its frame by more than the cache.
    #[error(
        "transform {parent} -> {child} at {at:.3} s is older than the buffer keeps ({cache_s} s before the newest, {newest:.3} s)"
    )]
    TooOld {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// Its stamp, s.
        at: f64,
        /// The newest stamp of the frame, s.
        newest: f64,
        /// The cache's length, s.
        cache_s: f64,
    },
    /// A transform whose parent lies below its child: the tree would become a loop.
    #[error("transform {parent} -> {child} would close a loop: `{parent}` lies below `{child}`")]
    Loop {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
    },
    /// The buffer holds [`MAX_FRAMES`] frames already.
    #[error("transform {parent} -> {child}: the buffer holds {MAX_FRAMES} frames already")]
    TooManyFrames {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
    },
    /// A frame no transform has named.
    #[error("frame `{0}` is not in TF (no transform on /tf or /tf_static names it)")]
    UnknownFrame(String),
    /// Two frames of different trees.
    #[error("`{target}` and `{from}` are not connected in TF (two separate trees)")]
    NotConnected {
        /// The target frame.
        target: String,
        /// The source frame.
        from: String,
    },
    /// A time outside the stored transforms of a link by more than the tolerance.
    #[error(
        "transform {parent} -> {child} at {at:.3} s is not known: TF holds it from {oldest:.3} to {newest:.3} s"
    )]
    Extrapolation {
        /// The link's parent frame.
        parent: String,
        /// The link's child frame.
        child: String,
        /// The time asked, s.
        at: f64,
        /// The link's oldest stamp, s.
        oldest: f64,
        /// Its newest, s.
        newest: f64,
    },
}

impl TfError {
    /// A short, fixed name of the error's kind, for counting and rate-limiting.
    pub fn kind(&self) -> &'static str {
        match self {
            TfError::BadFrameName(_) => "bad frame name",
            TfError::SelfTransform(_) => "self transform",
            TfError::BadTransform { .. } => "bad transform",
            TfError::NoStamp { .. } => "no stamp",
            TfError::TooOld { .. } => "too old",
            TfError::Loop { .. } => "loop",
            TfError::TooManyFrames { .. } => "too many frames",
            TfError::UnknownFrame(_) => "unknown frame",
            TfError::NotConnected { .. } => "not connected",
            TfError::Extrapolation { .. } => "extrapolation",
        }
    }
}

/// A frame name as tf2 takes it: without a leading `/`.
pub fn frame_name(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// One frame's place in its parent.
#[derive(Clone, Debug)]
struct Link {
    parent: String,
    at: Placement,
}

#[derive(Clone, Debug)]
enum Placement {
    Static(Isometry3<f64>),
    /// Sorted by stamp, never empty.
    Dynamic(VecDeque<(f64, Isometry3<f64>)>),
}

/// The transform tree; see the [module](self).
#[derive(Clone, Debug)]
pub struct TfBuffer {
    links: HashMap<String, Link>,
    cache_s: f64,
    tolerance_s: f64,
}

impl TfBuffer {
    /// An empty buffer keeping `cache_s` seconds of dynamic transforms and taking the nearest
    /// stored transform for times at most `tolerance_s` outside them (both clamped to be
    /// finite and at least 0).
    pub fn new(cache_s: f64, tolerance_s: f64) -> Self {
        let clamp = |v: f64| if v.is_finite() { v.max(0.0) } else { 0.0 };
        Self {
            links: HashMap::new(),
            cache_s: clamp(cache_s),
            tolerance_s: clamp(tolerance_s),
        }
    }

    /// Sets the tolerance of [`TfBuffer::new`].
    pub fn set_tolerance(&mut self, tolerance_s: f64) {
        self.tolerance_s = if tolerance_s.is_finite() {
            tolerance_s.max(0.0)
        } else {
            0.0
        };
    }

    /// The number of frames that have a parent.
    pub fn len(&self) -> usize {
        self.links.len()
    }

    /// `true` when no transform is held.
    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }

    /// Forgets every dynamic transform (a clock that went back makes their stamps
    /// meaningless); static ones stay.
    pub fn clear_dynamic(&mut self) {
        self.links
            .retain(|_, l| matches!(l.at, Placement::Static(_)));
    }

    /// Keeps a transform placing `child` in `parent`: static with `stamp` `None` (from
    /// `/tf_static`), else dynamic at `stamp` seconds. A frame takes one parent: a transform
    /// naming another parent for it, or static where it was dynamic (or the reverse),
    /// replaces what it had.
    ///
    /// # Errors
    /// [`TfError::BadFrameName`], [`TfError::SelfTransform`], [`TfError::BadTransform`] (a
    /// value not finite), [`TfError::NoStamp`] (a dynamic stamp that is not finite and
    /// positive), [`TfError::TooOld`], [`TfError::Loop`], [`TfError::TooManyFrames`]; the
    /// buffer is then unchanged.
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        transform: Isometry3<f64>,
        stamp: Option<f64>,
    ) -> Result<(), TfError> {
        let (parent, child) = (frame_name(parent), frame_name(child));
        for name in [parent, child] {
            if name.is_empty() || name.len() > MAX_FRAME_NAME {
                return Err(TfError::BadFrameName(crate::convert::peer_text(name)));
            }
        }
        let names = || (parent.to_owned(), child.to_owned());
        if parent == child {
            return Err(TfError::SelfTransform(parent.to_owned()));
        }
        let v = transform.translation.vector;
        let q = transform.rotation.quaternion();
        if !(v.iter().all(|x| x.is_finite()) && q.coords.iter().all(|x| x.is_finite())) {
            let (parent, child) = names();
            return Err(TfError::BadTransform {
                parent,
                child,
                why: "a value is not finite",
            });
        }
        if let Some(t) = stamp
            && !(t.is_finite() && t > 0.0)
        {
            let (parent, child) = names();
            return Err(TfError::NoStamp { parent, child });
        }
        if self.ancestors(parent).any(|a| a == child) {
            let (parent, child) = names();
            return Err(TfError::Loop { parent, child });
        }
        let new_frames = usize::from(!self.links.contains_key(child));
        if self.links.len() + new_frames > MAX_FRAMES {
            let (parent, child) = names();
            return Err(TfError::TooManyFrames { parent, child });
        }
        let cache_s = self.cache_s;
        match (self.links.get_mut(child), stamp) {
            (Some(link), Some(t)) if link.parent == parent => match &mut link.at {
                Placement::Dynamic(samples) => {
                    let newest = samples.back().map_or(t, |s| s.0);
                    if t < newest - cache_s {
                        let (parent, child) = names();
                        return Err(TfError::TooOld {
                            parent,
                            child,
                            at: t,
                            newest,
                            cache_s,
                        });
                    }
                    let i = samples.partition_point(|s| s.0 < t);
                    if samples.get(i).is_some_and(|s| s.0 == t) {
                        samples[i].1 = transform;
                    } else {
                        samples.insert(i, (t, transform));
                    }
                    let newest = samples.back().map_or(t, |s| s.0);
                    while samples.len() > MAX_SAMPLES
                        || samples.front().is_some_and(|s| s.0 < newest - cache_s)
                    {
                        samples.pop_front();
                    }
                }
                at @ Placement::Static(_) => {
                    *at = Placement::Dynamic(VecDeque::from([(t, transform)]));
                }
            },
            (link, _) => {
                let at = match stamp {
                    Some(t) => Placement::Dynamic(VecDeque::from([(t, transform)])),
                    None => Placement::Static(transform),
                };
                let fresh = Link {
                    parent: parent.to_owned(),
                    at,
                };
                match link {
                    Some(l) => *l = fresh,
                    None => {
                        self.links.insert(child.to_owned(), fresh);
                    }
                }
            }
        }
        Ok(())
    }

    /// Keeps a `geometry_msgs/TransformStamped`, static or not; see [`TfBuffer::insert`].
    ///
    /// # Errors
    /// As [`TfBuffer::insert`], and [`TfError::BadTransform`] for a quaternion whose norm is
    /// not 1 (within 10⁻³).
    pub fn insert_msg(&mut self, msg: &TransformStamped, is_static: bool) -> Result<(), TfError> {
        let t = &msg.transform;
        let r = &t.rotation;
        let q = Quaternion::new(r.w, r.x, r.y, r.z);
        let norm = q.norm();
        if norm.is_finite() && (norm - 1.0).abs() > QUATERNION_TOLERANCE {
            return Err(TfError::BadTransform {
                parent: crate::convert::peer_text(frame_name(&msg.header.frame_id)),
                child: crate::convert::peer_text(frame_name(&msg.child_frame_id)),
                why: "the rotation's quaternion is not of unit norm",
            });
        }
        let rotation = if norm.is_finite() && norm > 0.0 {
            UnitQuaternion::new_unchecked(q / norm)
        } else {
            // Not finite: insert refuses it by its values.
            UnitQuaternion::new_unchecked(q)
        };
        let iso = Isometry3::from_parts(
            Translation3::new(t.translation.x, t.translation.y, t.translation.z),
            rotation,
        );
        let stamp = (!is_static).then(|| msg.header.stamp.as_secs_f64());
        self.insert(&msg.header.frame_id, &msg.child_frame_id, iso, stamp)
    }

    /// The frames above `frame`, its parent first, at most [`MAX_DEPTH`].
    fn ancestors<'a>(&'a self, frame: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        let mut at = Some(frame);
        std::iter::from_fn(move || {
            let up = self.links.get(at?).map(|l| l.parent.as_str());
            at = up;
            up
        })
        .take(MAX_DEPTH)
    }

    /// `true` when `ancestor` lies above `frame` in its tree (tf2's "parent of a parent").
    pub fn is_above(&self, ancestor: &str, frame: &str) -> bool {
        let (ancestor, frame) = (frame_name(ancestor), frame_name(frame));
        self.ancestors(frame).any(|a| a == ancestor)
    }

    /// `true` when some transform names `frame`.
    pub fn knows(&self, frame: &str) -> bool {
        let frame = frame_name(frame);
        self.links.contains_key(frame) || self.links.values().any(|l| l.parent == frame)
    }

    /// The isometry taking points given in `source` to `target` at time `at` (s), or at the
    /// latest time every link of the chain knows with `at` `None` (tf2's time zero).
    ///
    /// # Errors
    /// [`TfError::UnknownFrame`], [`TfError::NotConnected`], [`TfError::Extrapolation`].
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        at: Option<f64>,
    ) -> Result<Isometry3<f64>, TfError> {
        let (target, source) = (frame_name(target), frame_name(source));
        if target == source {
            return Ok(Isometry3::identity());
        }
        // Each frame's chain, itself first, up to its root: borrowed, as this runs for every
        // cloud and image.
        let from_source: Vec<&str> = std::iter::once(source)
            .chain(self.ancestors(source))
            .collect();
        let from_target: Vec<&str> = std::iter::once(target)
            .chain(self.ancestors(target))
            .collect();
        let Some((si, ti)) = from_source
            .iter()
            .enumerate()
            .find_map(|(i, f)| from_target.iter().position(|g| g == f).map(|j| (i, j)))
        else {
            // Only on the way out: which frame TF has never heard of, if one.
            for f in [source, target] {
                if !self.knows(f) {
                    return Err(TfError::UnknownFrame(crate::convert::peer_text(f)));
                }
            }
            return Err(TfError::NotConnected {
                target: crate::convert::peer_text(target),
                from: crate::convert::peer_text(source),
            });
        };
        let at = match at {
            Some(t) => t,
            None => from_source[..si]
                .iter()
                .chain(&from_target[..ti])
                .filter_map(|f| match &self.links[*f].at {
                    Placement::Dynamic(s) => s.back().map(|s| s.0),
                    Placement::Static(_) => None,
                })
                .reduce(f64::min)
                .unwrap_or(0.0),
        };
        // The common ancestor's pose of each, by composing child-in-parent links.
        let to_common = |chain: &[&str]| -> Result<Isometry3<f64>, TfError> {
            let mut iso = Isometry3::identity();
            for f in chain {
                iso = self.at(f, at)? * iso;
            }
            Ok(iso)
        };
        let source_in_common = to_common(&from_source[..si])?;
        let target_in_common = to_common(&from_target[..ti])?;
        Ok(target_in_common.inverse() * source_in_common)
    }

    /// `child` in its parent at `at`.
    fn at(&self, child: &str, at: f64) -> Result<Isometry3<f64>, TfError> {
        let link = &self.links[child];
        let samples = match &link.at {
            Placement::Static(iso) => return Ok(*iso),
            Placement::Dynamic(s) => s,
        };
        let (Some(first), Some(last)) = (samples.front(), samples.back()) else {
            return Err(TfError::UnknownFrame(child.to_owned()));
        };
        let extrapolation = || TfError::Extrapolation {
            parent: link.parent.clone(),
            child: child.to_owned(),
            at,
            oldest: first.0,
            newest: last.0,
        };
        if at <= first.0 {
            return (first.0 - at <= self.tolerance_s)
                .then_some(first.1)
                .ok_or_else(extrapolation);
        }
        if at >= last.0 {
            return (at - last.0 <= self.tolerance_s)
                .then_some(last.1)
                .ok_or_else(extrapolation);
        }
        let i = samples.partition_point(|s| s.0 < at);
        let ((t0, a), (t1, b)) = (samples[i - 1], samples[i]);
        let f = (at - t0) / (t1 - t0);
        Ok(interpolate(&a, &b, f))
    }
}

/// The isometry a fraction `f` of the way from `a` to `b`: the translation linearly, the
/// rotation by slerp (the nearer of the two when they are half a turn apart, where slerp has
/// no single path).
fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, f: f64) -> Isometry3<f64> {
    let v: Vector3<f64> = a.translation.vector.lerp(&b.translation.vector, f);
    let r = a
        .rotation
        .try_slerp(&b.rotation, f, 1e-9)
        .unwrap_or(if f < 0.5 { a.rotation } else { b.rotation });
    Isometry3::from_parts(Translation3::from(v), r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, Time, Transform};
    use core::f64::consts::FRAC_PI_2;
    use nalgebra::Point3;

    fn iso(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::new(Vector3::new(x, y, z), Vector3::z() * yaw)
    }

    fn near(a: Point3<f64>, b: [f64; 3]) -> bool {
        (a - Point3::from(b)).norm() < 1e-9
    }

    /// map -> odom (3, 1), turned 90 degrees; odom -> base_link at (2, 0) at t = 10 and
    /// (4, 0) at t = 12; base_link -> lidar static, 0.9 m up; base_link -> camera 0.4 m ahead.
    fn robot() -> TfBuffer {
        let mut tf = TfBuffer::new(10.0, 0.1);
        tf.insert("map", "odom", iso(3.0, 1.0, 0.0, FRAC_PI_2), Some(10.0))
            .unwrap();
        tf.insert("map", "odom", iso(3.0, 1.0, 0.0, FRAC_PI_2), Some(12.0))
            .unwrap();
        tf.insert("odom", "base_link", iso(2.0, 0.0, 0.0, 0.0), Some(10.0))
            .unwrap();
        tf.insert("odom", "base_link", iso(4.0, 0.0, 0.0, 0.0), Some(12.0))
            .unwrap();
        tf.insert("base_link", "lidar", iso(0.0, 0.0, 0.9, 0.0), None)
            .unwrap();
        tf.insert("/base_link", "/camera", iso(0.4, 0.0, 0.85, 0.0), None)
            .unwrap();
        tf
    }

    #[test]
    fn a_chain_composes_as_computed_by_hand() {
        let tf = robot();
        // The lidar's origin: (0, 0, 0.9) in base_link, (2, 0, 0.9) in odom at t = 10, and
        // in map turned a quarter (0, 2) and moved by (3, 1).
        let t = tf.lookup("map", "lidar", Some(10.0)).unwrap();
        assert!(near(t * Point3::origin(), [3.0, 3.0, 0.9]));
        // A point 1 m ahead of the lidar points along map's y.
        assert!(near(t * Point3::new(1.0, 0.0, 0.0), [3.0, 4.0, 0.9]));
        // The way back.
        let back = tf.lookup("lidar", "map", Some(10.0)).unwrap();
        assert!(near(back * Point3::new(3.0, 3.0, 0.9), [0.0, 0.0, 0.0]));
        // Two siblings: the camera's origin seen from the lidar.
        let c = tf.lookup("lidar", "camera", Some(11.0)).unwrap();
        assert!(near(c * Point3::origin(), [0.4, 0.0, -0.05]));
        assert_eq!(
            tf.lookup("odom", "/odom", None).unwrap(),
            Isometry3::identity()
        );
        assert!(tf.is_above("map", "lidar") && !tf.is_above("lidar", "map"));
    }

    #[test]
    fn between_stamps_it_interpolates_and_outside_them_it_refuses() {
        let tf = robot();
        let mid = tf.lookup("odom", "base_link", Some(11.0)).unwrap();
        assert!(near(mid * Point3::origin(), [3.0, 0.0, 0.0]));
        // Within the tolerance of either end: the end.
        let late = tf.lookup("odom", "base_link", Some(12.05)).unwrap();
        assert!(near(late * Point3::origin(), [4.0, 0.0, 0.0]));
        let early = tf.lookup("odom", "base_link", Some(9.95)).unwrap();
        assert!(near(early * Point3::origin(), [2.0, 0.0, 0.0]));
        let e = tf.lookup("map", "lidar", Some(12.5)).unwrap_err();
        assert!(
            matches!(e, TfError::Extrapolation { ref child, .. } if child == "odom" || child == "base_link"),
            "{e}"
        );
        // A rotation halfway by slerp.
        let mut spin = TfBuffer::new(10.0, 0.0);
        spin.insert("odom", "base_link", iso(0.0, 0.0, 0.0, 0.0), Some(1.0))
            .unwrap();
        spin.insert(
            "odom",
            "base_link",
            iso(0.0, 0.0, 0.0, FRAC_PI_2),
            Some(2.0),
        )
        .unwrap();
        let half = spin.lookup("odom", "base_link", Some(1.5)).unwrap();
        assert!((half.rotation.euler_angles().2 - FRAC_PI_2 / 2.0).abs() < 1e-9);
    }

    #[test]
    fn the_latest_time_is_the_newest_every_link_knows() {
        let mut tf = robot();
        // odom -> base_link moves on to t = 13; map -> odom stays at 12.
        tf.insert("odom", "base_link", iso(6.0, 0.0, 0.0, 0.0), Some(13.0))
            .unwrap();
        let t = tf.lookup("map", "base_link", None).unwrap();
        // At 12: base_link at (4, 0) in odom, (3, 5) in map.
        assert!(near(t * Point3::origin(), [3.0, 5.0, 0.0]));
        let t = tf.lookup("odom", "lidar", None).unwrap();
        assert!(near(t * Point3::origin(), [6.0, 0.0, 0.9]));
    }

    #[test]
    fn bad_transforms_are_refused_and_change_nothing() {
        let mut tf = robot();
        let before = tf.lookup("map", "lidar", Some(11.0)).unwrap();
        let nan = iso(f64::NAN, 0.0, 0.0, 0.0);
        let cases = [
            ("lidar", "map", iso(0.0, 0.0, 0.0, 0.0), Some(11.0), "loop"),
            (
                "odom",
                "odom",
                iso(0.0, 0.0, 0.0, 0.0),
                Some(11.0),
                "self transform",
            ),
            ("odom", "base_link", nan, Some(11.0), "bad transform"),
            (
                "",
                "base_link",
                iso(0.0, 0.0, 0.0, 0.0),
                Some(11.0),
                "bad frame name",
            ),
            (
                "odom",
                "base_link",
                iso(0.0, 0.0, 0.0, 0.0),
                Some(0.0),
                "no stamp",
            ),
            (
                "odom",
                "base_link",
                iso(9.0, 0.0, 0.0, 0.0),
                Some(1.0),
                "too old",
            ),
        ];
        for (parent, child, t, stamp, kind) in cases {
            let e = tf.insert(parent, child, t, stamp).unwrap_err();
            assert_eq!(e.kind(), kind, "{parent} -> {child}: {e}");
        }
        assert_eq!(tf.lookup("map", "lidar", Some(11.0)).unwrap(), before);
        let msg = TransformStamped {
            header: Header {
                stamp: Time::from_secs_f64(11.0),
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            transform: Transform {
                rotation: crate::msg::Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 2.0,
                },
                ..Transform::default()
            },
        };
        assert_eq!(
            tf.insert_msg(&msg, false).unwrap_err().kind(),
            "bad transform"
        );
        assert_eq!(
            tf.lookup("map", "gps", None).unwrap_err(),
            TfError::UnknownFrame("gps".into())
        );
        tf.insert("earth", "gps", iso(0.0, 0.0, 0.0, 0.0), None)
            .unwrap();
        assert_eq!(
            tf.lookup("map", "gps", None).unwrap_err().kind(),
            "not connected"
        );
    }

    #[test]
    fn the_buffer_is_bounded_in_frames_and_samples() {
        let mut tf = TfBuffer::new(1e9, 0.0);
        for i in 0..MAX_FRAMES {
            tf.insert("base_link", &format!("f{i}"), iso(0.0, 0.0, 0.0, 0.0), None)
                .unwrap();
        }
        let e = tf
            .insert("base_link", "one_more", iso(0.0, 0.0, 0.0, 0.0), None)
            .unwrap_err();
        assert_eq!(e.kind(), "too many frames");
        // A frame already held may still be updated.
        tf.insert("base_link", "f0", iso(1.0, 0.0, 0.0, 0.0), None)
            .unwrap();
        let mut tf = TfBuffer::new(1e9, 0.0);
        for i in 0..MAX_SAMPLES + 10 {
            tf.insert(
                "odom",
                "base_link",
                iso(i as f64, 0.0, 0.0, 0.0),
                Some(1.0 + i as f64),
            )
            .unwrap();
        }
        let Placement::Dynamic(s) = &tf.links["base_link"].at else {
            panic!("dynamic")
        };
        assert_eq!(s.len(), MAX_SAMPLES);
        assert_eq!(s.front().unwrap().0, 11.0);
        // Out of order, a stamp between two is placed between them.
        let mut tf = TfBuffer::new(10.0, 0.0);
        for t in [3.0, 1.0, 2.0] {
            tf.insert("odom", "base_link", iso(t, 0.0, 0.0, 0.0), Some(t))
                .unwrap();
        }
        let p = tf.lookup("odom", "base_link", Some(1.5)).unwrap() * Point3::origin();
        assert!(near(p, [1.5, 0.0, 0.0]));
        // Samples older than the cache before the newest go.
        tf.insert("odom", "base_link", iso(20.0, 0.0, 0.0, 0.0), Some(20.0))
            .unwrap();
        assert_eq!(
            tf.lookup("odom", "base_link", Some(3.0))
                .unwrap_err()
                .kind(),
            "extrapolation"
        );
    }

    #[test]
    fn a_new_parent_or_kind_replaces_the_old_and_clearing_keeps_statics() {
        let mut tf = robot();
        tf.insert("odom", "lidar", iso(1.0, 0.0, 0.0, 0.0), Some(12.0))
            .unwrap();
        assert!(!tf.is_above("base_link", "lidar"));
        let p = tf.lookup("odom", "lidar", Some(12.0)).unwrap() * Point3::origin();
        assert!(near(p, [1.0, 0.0, 0.0]));
        tf.clear_dynamic();
        assert!(!tf.knows("lidar") && tf.knows("camera"));
        assert!(tf.lookup("base_link", "camera", None).is_ok());
    }
}
