//! Conversions between the ROS 2 messages and VERN-rs's types. Every one checks its message
//! and names what is wrong; none panics on any message.

use nalgebra::{Isometry3, Point3};
use vern_nav::vern_core::{Grid, Odom, Point2, Pose2, Twist2, wrap_angle};
use vern_nav::vern_costmap::{PinholeIntrinsics, PointCloud2View};

use crate::msg::{
    CameraInfo, Header, Image, MapMetaData, OccupancyGrid, Odometry, PointCloud2, PointField, Pose,
    PoseStamped, Quaternion, Time, Transform, TransformStamped, Twist, Vector3,
};

/// Why a message was refused. Text that came from the message (an encoding, a frame name) is
/// cut to [`PEER_TEXT`] characters, so that a refusal's size does not depend on what a peer
/// sends.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// The cloud has no point at all (`height` or `width` is zero): no lidar, not a clear
    /// field of view.
    #[error("PointCloud2 of {height} x {width} points holds no point")]
    EmptyCloud {
        /// Its rows.
        height: u32,
        /// Its points a row.
        width: u32,
    },
    /// Too few of the cloud's points have finite coordinates to show the ground around the
    /// robot (a covered or restarting lidar).
    #[error("PointCloud2 has {finite} finite points, fewer than lidar.min_points = {min}")]
    TooFewPoints {
        /// Points with three finite coordinates.
        finite: usize,
        /// The least the node takes.
        min: usize,
    },
    /// More points than the node reads in one cloud.
    #[error("PointCloud2 of {height} x {width} points is more than lidar.max_points = {max}")]
    TooManyPoints {
        /// Its rows.
        height: u32,
        /// Its points a row.
        width: u32,
        /// The most the node reads.
        max: usize,
    },
    /// The cloud has no field of this name.
    #[error("PointCloud2 has no field `{0}`")]
    MissingField(&'static str),
    /// A coordinate field is not one FLOAT32.
    #[error(
        "PointCloud2 field `{name}` has datatype {datatype} x {count}; the node reads x, y and z as one FLOAT32 (7) each"
    )]
    FieldType {
        /// The field.
        name: &'static str,
        /// Its datatype code.
        datatype: u8,
        /// Its element count.
        count: u32,
    },
    /// The cloud's sizes do not describe its data.
    #[error("PointCloud2 layout: {0}")]
    CloudLayout(String),
    /// An image encoding the node does not read.
    #[error("Image encoding `{0}` is not read; publish rgb8 or bgr8")]
    Encoding(String),
    /// The image's sizes do not describe its data.
    #[error("Image layout: {0}")]
    ImageLayout(String),
    /// A pose or twist value that is not finite, or a quaternion of zero length.
    #[error("{0} is not a finite pose")]
    BadPose(&'static str),
    /// A message in a frame the node cannot use.
    #[error("{what} is in frame `{got}`, expected `{expected}`")]
    Frame {
        /// The message.
        what: &'static str,
        /// Its frame.
        got: String,
        /// The frame it must be in.
        expected: String,
    },
    /// Camera intrinsics the cost map cannot use.
    #[error("CameraInfo: {0}")]
    Intrinsics(String),
}

/// The most characters of a message's own text a [`ConvertError`] keeps.
pub const PEER_TEXT: usize = 64;

/// `text` cut to [`PEER_TEXT`] characters (a longer one ends in `...`).
pub fn peer_text(text: &str) -> String {
    match text.char_indices().nth(PEER_TEXT) {
        Some((i, _)) => format!("{}...", &text[..i]),
        None => text.to_string(),
    }
}

impl ConvertError {
    /// A short, fixed name of the refusal's kind, for counting and rate-limiting refusals
    /// whatever their text.
    pub fn kind(&self) -> &'static str {
        match self {
            ConvertError::EmptyCloud { .. } => "empty cloud",
            ConvertError::TooFewPoints { .. } => "too few points",
            ConvertError::TooManyPoints { .. } => "too many points",
            ConvertError::MissingField(_) => "missing field",
            ConvertError::FieldType { .. } => "field type",
            ConvertError::CloudLayout(_) => "cloud layout",
            ConvertError::Encoding(_) => "encoding",
            ConvertError::ImageLayout(_) => "image layout",
            ConvertError::BadPose(_) => "bad pose",
            ConvertError::Frame { .. } => "frame",
            ConvertError::Intrinsics(_) => "intrinsics",
        }
    }
}

/// How many points a cloud may hold to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CloudLimits {
    /// The fewest points with finite coordinates a cloud must hold.
    pub min_points: usize,
    /// The most points (finite or not) the node reads from one cloud.
    pub max_points: usize,
}

impl Default for CloudLimits {
    fn default() -> Self {
        Self {
            min_points: 0,
            max_points: usize::MAX,
        }
    }
}

/// What [`cloud_points`] read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CloudRead {
    /// The cloud's rows (`height`): its rings when organised, 1 when not.
    pub rows: usize,
    /// Points with three finite coordinates.
    pub finite: usize,
}

impl CloudRead {
    /// The rings of an organised cloud (more than one row), `None` for an unorganised one.
    pub fn rings(&self) -> Option<usize> {
        (self.rows > 1).then_some(self.rows)
    }
}

/// The byte offset of the FLOAT32 field `name`.
fn float_field(fields: &[PointField], name: &'static str) -> Result<usize, ConvertError> {
    let f = fields
        .iter()
        .find(|f| f.name == name)
        .ok_or(ConvertError::MissingField(name))?;
    // count 0 is what some drivers write for a scalar.
    if f.datatype != PointField::FLOAT32 || f.count > 1 {
        return Err(ConvertError::FieldType {
            name,
            datatype: f.datatype,
            count: f.count,
        });
    }
    Ok(f.offset as usize)
}

/// Reads a cloud's points into `out` (cleared first), row after row, each moved into the
/// robot frame by `mount` (the cloud's frame in the robot frame; `None` when the cloud is in
/// it already). Rows stay in order, so an organised cloud of `height` rings stays ring-major.
///
/// Any field order, extra fields, padding inside `point_step` and after each row
/// (`row_step`), and both endiannesses are read. The layout is checked against the data
/// before anything is reserved, so the memory taken is bounded by the message's own size and
/// by `limits.max_points`.
///
/// # Errors
/// [`ConvertError::EmptyCloud`] for a cloud of no point; [`ConvertError::TooManyPoints`]
/// beyond `limits.max_points`; [`ConvertError::MissingField`] and
/// [`ConvertError::FieldType`] when x, y or z is absent or not one FLOAT32;
/// [`ConvertError::CloudLayout`] when a field lies outside the step, a row is longer than
/// `row_step`, or `data` is shorter than its rows; [`ConvertError::TooFewPoints`] when fewer
/// than `limits.min_points` points are finite (`out` is then left empty).
///
/// # Examples
/// ```
/// use vern_ros2::convert::{cloud_points, CloudLimits};
/// use vern_ros2::msg::{PointCloud2, PointField};
/// let field = |name: &str, offset| PointField { name: name.into(), offset, datatype: 7, count: 1 };
/// let mut data = Vec::new();
/// for v in [1.0f32, 2.0, 0.5, 0.0] { data.extend_from_slice(&v.to_le_bytes()); }
/// let msg = PointCloud2 {
///     height: 1, width: 1, point_step: 16, row_step: 16, data,
///     fields: vec![field("x", 0), field("y", 4), field("z", 8), field("intensity", 12)],
///     ..Default::default()
/// };
/// let mut points = Vec::new();
/// let read = cloud_points(&msg, None, CloudLimits::default(), &mut points)?;
/// assert_eq!(points, vec![[1.0, 2.0, 0.5]]);
/// assert_eq!((read.rows, read.finite, read.rings()), (1, 1, None));
/// # Ok::<(), vern_ros2::convert::ConvertError>(())
/// ```
pub fn cloud_points(
    msg: &PointCloud2,
    mount: Option<&Isometry3<f32>>,
    limits: CloudLimits,
    out: &mut Vec<[f32; 3]>,
) -> Result<CloudRead, ConvertError> {
    out.clear();
    let (h, w) = (msg.height, msg.width);
    if h == 0 || w == 0 {
        return Err(ConvertError::EmptyCloud {
            height: h,
            width: w,
        });
    }
    let (height, width) = (h as usize, w as usize);
    let too_many = ConvertError::TooManyPoints {
        height: h,
        width: w,
        max: limits.max_points,
    };
    let points = height.checked_mul(width).ok_or(too_many.clone())?;
    if points > limits.max_points {
        return Err(too_many);
    }
    let offsets = [
        float_field(&msg.fields, "x")?,
        float_field(&msg.fields, "y")?,
        float_field(&msg.fields, "z")?,
    ];
    let point_step = msg.point_step as usize;
    let row_step = msg.row_step as usize;
    let layout = |why: String| ConvertError::CloudLayout(why);
    if let Some(&o) = offsets.iter().find(|&&o| o.saturating_add(4) > point_step) {
        return Err(layout(format!(
            "a coordinate at byte {o} does not fit in point_step {point_step}"
        )));
    }
    let row_bytes = width
        .checked_mul(point_step)
        .ok_or_else(|| layout("width x point_step overflows".into()))?;
    if row_bytes > row_step {
        return Err(layout(format!(
            "row of {width} x {point_step} bytes is longer than row_step {row_step}"
        )));
    }
    let needed = (height - 1)
        .checked_mul(row_step)
        .and_then(|n| n.checked_add(row_bytes))
        .ok_or_else(|| layout("height x row_step overflows".into()))?;
    if msg.data.len() < needed {
        return Err(layout(format!(
            "data holds {} bytes, {height} rows need {needed}",
            msg.data.len()
        )));
    }
    // Every point now has its 12 bytes in `data`: the reservation is bounded by the message.
    out.try_reserve(points)
        .map_err(|_| layout(format!("{height} x {width} points do not fit in memory")))?;
    for r in 0..height {
        let start = r * row_step;
        let row = &msg.data[start..start + row_bytes];
        let view = PointCloud2View::new(row, point_step, offsets, msg.is_bigendian)
            .map_err(|e| layout(e.to_string()))?;
        out.extend(view.points().map(|p| match mount {
            Some(m) => {
                let q = m * Point3::new(p[0], p[1], p[2]);
                [q.x, q.y, q.z]
            }
            None => p,
        }));
    }
    let finite = out
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .count();
    if finite < limits.min_points {
        out.clear();
        return Err(ConvertError::TooFewPoints {
            finite,
            min: limits.min_points,
        });
    }
    Ok(CloudRead {
        rows: height,
        finite,
    })
}

/// An RGB image read from a `sensor_msgs/Image`: `width x height` pixels, 3 bytes each,
/// rows packed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RgbFrame {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// The pixels, `r, g, b` row after row, no padding.
    pub data: Vec<u8>,
}

/// Reads an `rgb8` or `bgr8` image (any `step` padding) into `out` as packed RGB.
///
/// # Errors
/// [`ConvertError::Encoding`] for any other encoding; [`ConvertError::ImageLayout`] for an
/// empty image, a `step` shorter than a row, or `data` shorter than its rows.
pub fn image_rgb(msg: &Image, out: &mut RgbFrame) -> Result<(), ConvertError> {
    let bgr = match msg.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        other => return Err(ConvertError::Encoding(peer_text(other))),
    };
    let (w, h, step) = (msg.width as usize, msg.height as usize, msg.step as usize);
    let layout = |why: String| ConvertError::ImageLayout(why);
    if w == 0 || h == 0 {
        return Err(layout(format!("{w} x {h} pixels")));
    }
    let row = w
        .checked_mul(3)
        .ok_or_else(|| layout("width overflows".into()))?;
    if step < row {
        return Err(layout(format!(
            "step {step} is shorter than a row of {row} bytes"
        )));
    }
    let needed = (h - 1)
        .checked_mul(step)
        .and_then(|n| n.checked_add(row))
        .ok_or_else(|| layout("height x step overflows".into()))?;
    if msg.data.len() < needed {
        return Err(layout(format!(
            "data holds {} bytes, {h} rows need {needed}",
            msg.data.len()
        )));
    }
    out.data.clear();
    out.data
        .try_reserve(row * h)
        .map_err(|_| layout(format!("{w} x {h} pixels do not fit in memory")))?;
    for r in 0..h {
        let src = &msg.data[r * step..r * step + row];
        if bgr {
            for px in src.chunks_exact(3) {
                out.data.extend_from_slice(&[px[2], px[1], px[0]]);
            }
        } else {
            out.data.extend_from_slice(src);
        }
    }
    out.width = msg.width;
    out.height = msg.height;
    Ok(())
}

/// The yaw of a quaternion (any length but zero), rad in `(-pi, pi]`: the heading of its
/// x axis projected on the ground.
///
/// # Errors
/// [`ConvertError::BadPose`] for a quaternion with a value that is not finite or of zero length.
pub fn yaw_of(q: &Quaternion) -> Result<f64, ConvertError> {
    let n2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    if !n2.is_finite() || n2 < 1e-12 {
        return Err(ConvertError::BadPose("orientation"));
    }
    let siny = 2.0 * (q.w * q.z + q.x * q.y);
    let cosy = q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z;
    Ok(wrap_angle(siny.atan2(cosy)))
}

/// The body's pose in odom and its velocity in the body frame, from `nav_msgs/Odometry`.
///
/// # Errors
/// [`ConvertError::Frame`] when the message's `header.frame_id` is not `odom_frame` (an empty
/// frame is taken as it); [`ConvertError::BadPose`] for a value that is not finite.
pub fn odometry(msg: &Odometry, odom_frame: &str) -> Result<(Pose2<Odom>, Twist2), ConvertError> {
    check_frame("Odometry", &msg.header.frame_id, odom_frame)?;
    let p = &msg.pose.pose.position;
    if !(p.x.is_finite() && p.y.is_finite()) {
        return Err(ConvertError::BadPose("Odometry position"));
    }
    let yaw = yaw_of(&msg.pose.pose.orientation)?;
    let t = &msg.twist.twist;
    let twist = Twist2::new(t.linear.x, t.linear.y, t.angular.z);
    if !(twist.vx.is_finite() && twist.vy.is_finite() && twist.wz.is_finite()) {
        return Err(ConvertError::BadPose("Odometry twist"));
    }
    Ok((Pose2::new(p.x, p.y, yaw), twist))
}

/// A goal from `geometry_msgs/PoseStamped` (RViz's and Nav2's goal tool), its position in
/// odom; the orientation is not used (VERN plans to a point).
///
/// # Errors
/// As [`odometry`].
pub fn goal(msg: &PoseStamped, odom_frame: &str) -> Result<Point2<Odom>, ConvertError> {
    check_frame("goal PoseStamped", &msg.header.frame_id, odom_frame)?;
    let p = &msg.pose.position;
    if !(p.x.is_finite() && p.y.is_finite()) {
        return Err(ConvertError::BadPose("goal position"));
    }
    Ok(Point2::new(p.x, p.y))
}

fn check_frame(what: &'static str, got: &str, expected: &str) -> Result<(), ConvertError> {
    let got = got.trim_start_matches('/');
    if got.is_empty() || got == expected.trim_start_matches('/') {
        Ok(())
    } else {
        Err(ConvertError::Frame {
            what,
            got: peer_text(got),
            expected: expected.to_string(),
        })
    }
}

/// The pinhole intrinsics of a `sensor_msgs/CameraInfo` (`K`'s focal lengths and principal
/// point, the image size). Distortion is not modelled: subscribe the node to a rectified image
/// (`image_rect_color`) when the lens distorts.
///
/// # Errors
/// [`ConvertError::Intrinsics`] when the intrinsics would not validate (a focal length that is
/// not positive, an empty image).
pub fn intrinsics(msg: &CameraInfo) -> Result<PinholeIntrinsics, ConvertError> {
    let i = PinholeIntrinsics {
        fx: msg.k[0],
        fy: msg.k[4],
        cx: msg.k[2],
        cy: msg.k[5],
        width: msg.width,
        height: msg.height,
    };
    i.validate()
        .map_err(|e| ConvertError::Intrinsics(e.to_string()))?;
    Ok(i)
}

/// `C_VA` (or any cost grid on the 0-100 scale) as a `nav_msgs/OccupancyGrid` in the robot's
/// frame `frame`: cells at or above `lethal` become 100, the others their cost rounded (at most
/// 99), NaN cells -1 (unknown). The grid's layout is the message's, row-major from the
/// lower-left cell, whose corner is the origin.
pub fn occupancy_grid(grid: &Grid<f32>, lethal: f32, frame: &str, stamp: Time) -> OccupancyGrid {
    let g = grid.geometry();
    let data = grid
        .data()
        .iter()
        .map(|&c| {
            if c.is_nan() {
                -1
            } else if c >= lethal {
                100
            } else {
                c.clamp(0.0, 99.0).round() as i8
            }
        })
        .collect();
    OccupancyGrid {
        header: Header {
            stamp,
            frame_id: frame.to_string(),
        },
        info: MapMetaData {
            map_load_time: stamp,
            resolution: g.resolution() as f32,
            width: g.width() as u32,
            height: g.height() as u32,
            origin: Pose {
                position: Vector3 {
                    x: g.origin().x,
                    y: g.origin().y,
                    z: 0.0,
                },
                orientation: Quaternion::default(),
            },
        },
        data,
    }
}

/// A VERN command as `geometry_msgs/Twist` (REP-103: x forward, y left, z counter-clockwise).
pub fn twist(cmd: Twist2) -> Twist {
    Twist {
        linear: Vector3 {
            x: cmd.vx,
            y: cmd.vy,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: cmd.wz,
        },
    }
}

/// A cloud of `points` as an organised `PointCloud2` of `rows` rows (rings; 1 when
/// unorganised), x, y and z FLOAT32 little endian, 12 bytes a point, in `frame`. NaN points
/// stay (a ray that returned nothing), so `is_dense` is false. The inverse of
/// [`cloud_points`].
///
/// # Errors
/// [`ConvertError::CloudLayout`] when `rows` is zero or does not divide the points, or the
/// cloud is too large for the message's 32-bit sizes.
pub fn point_cloud(
    points: &[[f32; 3]],
    rows: usize,
    frame: &str,
    stamp: Time,
) -> Result<PointCloud2, ConvertError> {
    let layout = |why: String| ConvertError::CloudLayout(why);
    if rows == 0 || !points.len().is_multiple_of(rows) {
        return Err(layout(format!(
            "{} points are not {rows} rows",
            points.len()
        )));
    }
    let width = points.len() / rows;
    let row_step = width
        .checked_mul(12)
        .and_then(|b| u32::try_from(b).ok())
        .ok_or_else(|| layout(format!("{width} points a row overflow row_step")))?;
    let field = |name: &str, offset| PointField {
        name: name.into(),
        offset,
        datatype: PointField::FLOAT32,
        count: 1,
    };
    let mut data = Vec::with_capacity(points.len() * 12);
    for p in points {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(PointCloud2 {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        height: rows as u32,
        width: width as u32,
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        is_bigendian: false,
        point_step: 12,
        row_step,
        data,
        is_dense: false,
    })
}

/// Packed RGB pixels as an `rgb8` `sensor_msgs/Image` in `frame`.
///
/// # Errors
/// [`ConvertError::ImageLayout`] when `rgb` is not `width x height x 3` bytes.
pub fn rgb_image(
    width: u32,
    height: u32,
    rgb: &[u8],
    frame: &str,
    stamp: Time,
) -> Result<Image, ConvertError> {
    let expected = (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(3));
    if expected != Some(rgb.len()) {
        return Err(ConvertError::ImageLayout(format!(
            "{} bytes are not {width} x {height} rgb8 pixels",
            rgb.len()
        )));
    }
    Ok(Image {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        height,
        width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: width * 3,
        data: rgb.to_vec(),
    })
}

/// Pinhole intrinsics as a `sensor_msgs/CameraInfo` without distortion (`plumb_bob`, zero
/// coefficients) in `frame`. The inverse of [`intrinsics`].
pub fn camera_info(i: &PinholeIntrinsics, frame: &str, stamp: Time) -> CameraInfo {
    CameraInfo {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        height: i.height,
        width: i.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            i.fx, 0.0, i.cx, 0.0, 0.0, i.fy, i.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..Default::default()
    }
}

/// A pose in odom and a body-frame velocity as `nav_msgs/Odometry` (`odom_frame` to
/// `base_frame`). The inverse of [`odometry`].
pub fn odometry_msg(
    pose: Pose2<Odom>,
    velocity: Twist2,
    odom_frame: &str,
    base_frame: &str,
    stamp: Time,
) -> Odometry {
    let mut msg = Odometry {
        header: Header {
            stamp,
            frame_id: odom_frame.into(),
        },
        child_frame_id: base_frame.into(),
        ..Default::default()
    };
    msg.pose.pose.position = Vector3 {
        x: pose.x,
        y: pose.y,
        z: 0.0,
    };
    msg.pose.pose.orientation = Quaternion::from_yaw(pose.yaw);
    msg.twist.twist = twist(velocity);
    msg
}

/// `iso` (a `child` pose in `parent`) as `geometry_msgs/TransformStamped`, for `/tf` or
/// `/tf_static`.
///
/// # Examples
/// ```
/// use nalgebra::Isometry3;
/// use vern_ros2::convert::transform_msg;
/// use vern_ros2::msg::Time;
/// let t = transform_msg("base_link", "lidar", &Isometry3::translation(0.0, 0.0, 0.9), Time::default());
/// assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("base_link", "lidar"));
/// assert_eq!((t.transform.translation.z, t.transform.rotation.w), (0.9, 1.0));
/// ```
pub fn transform_msg(
    parent: &str,
    child: &str,
    iso: &nalgebra::Isometry3<f64>,
    stamp: Time,
) -> TransformStamped {
    let v = iso.translation.vector;
    let q = iso.rotation.quaternion();
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: v.x,
                y: v.y,
                z: v.z,
            },
            rotation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}

/// The transform odom -> body of an odometry message, for `/tf`: its pose, its stamp, the
/// frames named by the node's parameters (an odometry message's own frames are checked by
/// [`odometry`]).
pub fn odom_transform(msg: &Odometry, odom_frame: &str, base_frame: &str) -> TransformStamped {
    let p = &msg.pose.pose;
    TransformStamped {
        header: Header {
            stamp: msg.header.stamp,
            frame_id: odom_frame.into(),
        },
        child_frame_id: base_frame.into(),
        transform: Transform {
            translation: p.position,
            rotation: p.orientation,
        },
    }
}

/// A goal in odom as `geometry_msgs/PoseStamped` (facing along odom's x axis).
pub fn goal_msg(goal: Point2<Odom>, odom_frame: &str, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp,
            frame_id: odom_frame.into(),
        },
        pose: Pose {
            position: Vector3 {
                x: goal.x,
                y: goal.y,
                z: 0.0,
            },
            orientation: Quaternion::default(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{PoseWithCovariance, TwistWithCovariance};
    use vern_nav::vern_core::GridGeometry;

    fn field(name: &str, offset: u32, datatype: u8) -> PointField {
        PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        }
    }

    /// A cloud of `points`, each `point_step` bytes with x, y, z at `offsets`, `row_pad` bytes
    /// after each row of `width` points.
    fn cloud(
        points: &[[f32; 3]],
        width: usize,
        point_step: usize,
        offsets: [u32; 3],
        row_pad: usize,
        big_endian: bool,
    ) -> PointCloud2 {
        let height = points.len() / width;
        let row_step = width * point_step + row_pad;
        let mut data = vec![0xAB; height * row_step];
        for (i, p) in points.iter().enumerate() {
            let base = (i / width) * row_step + (i % width) * point_step;
            for (k, v) in p.iter().enumerate() {
                let b = if big_endian {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                };
                let o = base + offsets[k] as usize;
                data[o..o + 4].copy_from_slice(&b);
            }
        }
        PointCloud2 {
            height: height as u32,
            width: width as u32,
            fields: vec![
                field("intensity", 12, PointField::FLOAT32),
                field("z", offsets[2], PointField::FLOAT32),
                field("x", offsets[0], PointField::FLOAT32),
                field("ring", 16, PointField::UINT16),
                field("y", offsets[1], PointField::FLOAT32),
            ],
            is_bigendian: big_endian,
            point_step: point_step as u32,
            row_step: row_step as u32,
            data,
            ..Default::default()
        }
    }

    fn read(
        msg: &PointCloud2,
        mount: Option<&Isometry3<f32>>,
        out: &mut Vec<[f32; 3]>,
    ) -> Result<CloudRead, ConvertError> {
        cloud_points(msg, mount, CloudLimits::default(), out)
    }

    fn sample() -> Vec<[f32; 3]> {
        (0..6)
            .map(|i| [i as f32, -(i as f32) * 0.5, 0.1 * i as f32])
            .collect()
    }

    #[test]
    fn messages_built_from_vern_types_read_back_the_same() {
        let pts = sample();
        let msg = point_cloud(&pts, 2, "base_link", Time::default()).unwrap();
        let mut back = Vec::new();
        assert_eq!(read(&msg, None, &mut back).map(|r| r.rows), Ok(2));
        assert_eq!(back, pts);
        assert!(point_cloud(&pts, 4, "base_link", Time::default()).is_err());
        let rgb: Vec<u8> = (0..2 * 3 * 3).map(|v| v as u8).collect();
        let img = rgb_image(2, 3, &rgb, "camera", Time::default()).unwrap();
        let mut frame = RgbFrame::default();
        image_rgb(&img, &mut frame).unwrap();
        assert_eq!(frame.data, rgb);
        assert!(rgb_image(2, 2, &rgb, "camera", Time::default()).is_err());
        let i = PinholeIntrinsics::default();
        assert_eq!(
            intrinsics(&camera_info(&i, "camera", Time::default())),
            Ok(i)
        );
        let pose = Pose2::new(1.0, -2.0, 2.5);
        let vel = Twist2::new(0.4, 0.0, 0.3);
        let (p, v) = odometry(
            &odometry_msg(pose, vel, "odom", "base_link", Time::default()),
            "odom",
        )
        .unwrap();
        assert!((p.yaw - 2.5).abs() < 1e-12 && p.x == 1.0 && p.y == -2.0);
        assert_eq!(v, vel);
        let g = Point2::new(3.0, 4.0);
        assert_eq!(goal(&goal_msg(g, "odom", Time::default()), "odom"), Ok(g));
    }

    #[test]
    fn cloud_reads_any_field_order_padding_and_endianness() {
        let pts = sample();
        for big in [false, true] {
            // x after z, 22-byte points with intensity and ring, 6 bytes after each row.
            let msg = cloud(&pts, 3, 22, [8, 4, 0], 6, big);
            let mut out = Vec::new();
            assert_eq!(read(&msg, None, &mut out).map(|r| r.rows), Ok(2));
            assert_eq!(out, pts, "big endian: {big}");
        }
    }

    #[test]
    fn cloud_mount_moves_points_into_the_body() {
        let msg = cloud(&[[1.0, 0.0, 0.0]], 1, 16, [0, 4, 8], 0, false);
        let mount = Isometry3::new(
            nalgebra::Vector3::new(0.2, 0.0, 0.5),
            nalgebra::Vector3::new(0.0, 0.0, core::f32::consts::FRAC_PI_2),
        );
        let mut out = Vec::new();
        read(&msg, Some(&mount), &mut out).unwrap();
        let p = out[0];
        assert!(
            (p[0] - 0.2).abs() < 1e-6 && (p[1] - 1.0).abs() < 1e-6 && (p[2] - 0.5).abs() < 1e-6
        );
    }

    #[test]
    fn cloud_refuses_float64_coordinates_and_missing_fields() {
        let mut msg = cloud(&sample(), 3, 22, [0, 4, 8], 0, false);
        msg.fields[2].datatype = PointField::FLOAT64;
        let mut out = Vec::new();
        assert!(matches!(
            read(&msg, None, &mut out),
            Err(ConvertError::FieldType {
                name: "x",
                datatype: 8,
                ..
            })
        ));
        msg.fields.remove(2);
        assert_eq!(
            read(&msg, None, &mut out),
            Err(ConvertError::MissingField("x"))
        );
    }

    #[test]
    fn cloud_refuses_sizes_that_do_not_fit_its_data() {
        let good = cloud(&sample(), 3, 22, [0, 4, 8], 0, false);
        let mut out = Vec::new();
        let mut short = good.clone();
        short.data.truncate(short.data.len() - 1);
        assert!(matches!(
            read(&short, None, &mut out),
            Err(ConvertError::CloudLayout(_))
        ));
        let mut narrow = good.clone();
        narrow.row_step = 10;
        assert!(matches!(
            read(&narrow, None, &mut out),
            Err(ConvertError::CloudLayout(_))
        ));
        let mut outside = good.clone();
        outside.fields[1].offset = 20; // z's 4 bytes run past the 22-byte step
        assert!(matches!(
            read(&outside, None, &mut out),
            Err(ConvertError::CloudLayout(_))
        ));
        let mut huge = good;
        huge.width = u32::MAX;
        huge.height = u32::MAX;
        huge.row_step = u32::MAX;
        assert!(read(&huge, None, &mut out).is_err());
    }

    #[test]
    fn an_empty_cloud_is_refused_not_read_as_a_clear_view() {
        let mut out = Vec::new();
        for (h, w) in [(0, 0), (0, 360), (16, 0)] {
            let msg = PointCloud2 {
                height: h,
                width: w,
                ..cloud(&sample(), 3, 22, [0, 4, 8], 0, false)
            };
            assert_eq!(
                read(&msg, None, &mut out),
                Err(ConvertError::EmptyCloud {
                    height: h,
                    width: w
                })
            );
        }
    }

    #[test]
    fn a_cloud_of_too_few_finite_points_is_refused() {
        let limits = |min_points| CloudLimits {
            min_points,
            max_points: usize::MAX,
        };
        let mut pts = sample();
        pts[0] = [f32::NAN; 3];
        pts[1][2] = f32::INFINITY;
        let msg = cloud(&pts, 3, 22, [0, 4, 8], 0, false);
        let mut out = Vec::new();
        let r = cloud_points(&msg, None, limits(4), &mut out).unwrap();
        assert_eq!((r.finite, out.len()), (4, 6));
        assert_eq!(
            cloud_points(&msg, None, limits(5), &mut out),
            Err(ConvertError::TooFewPoints { finite: 4, min: 5 })
        );
        assert!(out.is_empty());
        let nan = cloud(&[[f32::NAN; 3]; 6], 3, 22, [0, 4, 8], 0, false);
        assert!(matches!(
            cloud_points(&nan, None, limits(1), &mut out),
            Err(ConvertError::TooFewPoints { finite: 0, .. })
        ));
    }

    /// A peer's sizes cannot make the node reserve memory its data does not hold: a billion
    /// points of zero bytes each are refused before anything is reserved.
    #[test]
    fn sizes_beyond_the_data_reserve_nothing() {
        let mut out = Vec::new();
        let mut zero_step = cloud(&sample(), 3, 22, [0, 4, 8], 0, false);
        zero_step.width = 1_000_000_000;
        zero_step.point_step = 0;
        zero_step.row_step = 0;
        assert!(matches!(
            read(&zero_step, None, &mut out),
            Err(ConvertError::CloudLayout(_))
        ));
        assert_eq!(out.capacity(), 0);
        let capped = CloudLimits {
            min_points: 0,
            max_points: 5,
        };
        let six = cloud(&sample(), 3, 22, [0, 4, 8], 0, false);
        assert_eq!(
            cloud_points(&six, None, capped, &mut out),
            Err(ConvertError::TooManyPoints {
                height: 2,
                width: 3,
                max: 5
            })
        );
        assert_eq!(out.capacity(), 0);
    }

    #[test]
    fn text_from_a_peer_is_cut() {
        let mut out = RgbFrame::default();
        let long = "x".repeat(10_000);
        let e = image_rgb(&image(&long, 2, 2, 6), &mut out).unwrap_err();
        assert!(e.to_string().len() < 200, "{e}");
        assert_eq!(e.kind(), "encoding");
        let mut msg = PoseStamped::default();
        msg.header.frame_id = "é".repeat(1000);
        let e = goal(&msg, "odom").unwrap_err();
        assert!(e.to_string().chars().count() < 200, "{e}");
    }

    fn image(encoding: &str, w: u32, h: u32, step: u32) -> Image {
        let mut data = vec![0u8; (step * h) as usize];
        for r in 0..h as usize {
            for c in 0..w as usize {
                let o = r * step as usize + c * 3;
                data[o..o + 3].copy_from_slice(&[10 + c as u8, 20 + r as u8, 30]);
            }
        }
        Image {
            height: h,
            width: w,
            encoding: encoding.into(),
            step,
            data,
            ..Default::default()
        }
    }

    #[test]
    fn image_reads_rgb8_and_bgr8_with_step_padding() {
        let mut out = RgbFrame::default();
        image_rgb(&image("rgb8", 2, 2, 8), &mut out).unwrap();
        assert_eq!((out.width, out.height), (2, 2));
        assert_eq!(
            out.data,
            vec![10, 20, 30, 11, 20, 30, 10, 21, 30, 11, 21, 30]
        );
        image_rgb(&image("bgr8", 2, 2, 6), &mut out).unwrap();
        assert_eq!(&out.data[..6], &[30, 20, 10, 30, 20, 11]);
    }

    #[test]
    fn image_refuses_other_encodings_and_short_data() {
        let mut out = RgbFrame::default();
        assert_eq!(
            image_rgb(&image("mono8", 2, 2, 6), &mut out),
            Err(ConvertError::Encoding("mono8".into()))
        );
        let mut short = image("rgb8", 2, 2, 6);
        short.data.pop();
        assert!(matches!(
            image_rgb(&short, &mut out),
            Err(ConvertError::ImageLayout(_))
        ));
        let mut narrow = image("rgb8", 2, 2, 6);
        narrow.step = 5;
        assert!(matches!(
            image_rgb(&narrow, &mut out),
            Err(ConvertError::ImageLayout(_))
        ));
    }

    fn odom_msg(q: Quaternion) -> Odometry {
        Odometry {
            header: Header {
                frame_id: "odom".into(),
                ..Default::default()
            },
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Vector3 {
                        x: 1.0,
                        y: 2.0,
                        z: 0.4,
                    },
                    orientation: q,
                },
                ..Default::default()
            },
            twist: TwistWithCovariance {
                twist: twist(Twist2::new(0.5, 0.1, -0.2)),
                ..Default::default()
            },
        }
    }

    #[test]
    fn odometry_yaw_from_quaternions() {
        for yaw in [0.0, 0.7, -2.5, core::f64::consts::PI * 0.999] {
            let (pose, vel) = odometry(&odom_msg(Quaternion::from_yaw(yaw)), "odom").unwrap();
            assert!((pose.yaw - yaw).abs() < 1e-9, "{yaw}");
            assert_eq!((pose.x, pose.y), (1.0, 2.0));
            assert_eq!(vel, Twist2::new(0.5, 0.1, -0.2));
        }
        // Unnormalised, and with a small roll: the heading stays.
        let q = Quaternion::from_yaw(1.0);
        let scaled = Quaternion {
            x: q.x * 3.0,
            y: q.y * 3.0,
            z: q.z * 3.0,
            w: q.w * 3.0,
        };
        assert!((yaw_of(&scaled).unwrap() - 1.0).abs() < 1e-9);
        let r = nalgebra::UnitQuaternion::from_euler_angles(0.1, 0.0, 1.0);
        let rolled = Quaternion {
            x: r.i,
            y: r.j,
            z: r.k,
            w: r.w,
        };
        assert!((yaw_of(&rolled).unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn odometry_refuses_zero_quaternion_nan_and_other_frames() {
        let zero = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert_eq!(
            odometry(&odom_msg(zero), "odom"),
            Err(ConvertError::BadPose("orientation"))
        );
        let mut nan = odom_msg(Quaternion::default());
        nan.twist.twist.linear.x = f64::NAN;
        assert!(odometry(&nan, "odom").is_err());
        let mut map = odom_msg(Quaternion::default());
        map.header.frame_id = "map".into();
        assert!(matches!(
            odometry(&map, "odom"),
            Err(ConvertError::Frame { .. })
        ));
    }

    #[test]
    fn goal_in_odom_or_unnamed_frame() {
        let mut msg = PoseStamped::default();
        msg.pose.position.x = 5.0;
        assert_eq!(goal(&msg, "odom"), Ok(Point2::new(5.0, 0.0)));
        msg.header.frame_id = "/odom".into();
        assert!(goal(&msg, "odom").is_ok());
        msg.header.frame_id = "map".into();
        assert!(goal(&msg, "odom").is_err());
    }

    #[test]
    fn intrinsics_from_k_and_refusal_of_zero_focal_length() {
        let mut info = CameraInfo {
            width: 640,
            height: 480,
            k: [320.0, 0.0, 321.0, 0.0, 330.0, 239.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        let i = intrinsics(&info).unwrap();
        assert_eq!((i.fx, i.fy, i.cx, i.cy), (320.0, 330.0, 321.0, 239.0));
        info.k[0] = 0.0;
        assert!(intrinsics(&info).is_err());
    }

    #[test]
    fn occupancy_grid_layout_values_and_origin() {
        let geometry = GridGeometry::new(3, 2, 0.5, nalgebra::Point2::new(-0.75, -0.5)).unwrap();
        let mut grid = Grid::new(geometry, 0.0f32);
        grid.data_mut()
            .copy_from_slice(&[0.0, 12.4, 45.9, 46.0, 100.0, f32::NAN]);
        let msg = occupancy_grid(&grid, 46.0, "base_link", Time::default());
        assert_eq!(msg.data, vec![0, 12, 46, 100, 100, -1]);
        assert_eq!((msg.info.width, msg.info.height), (3, 2));
        assert_eq!(msg.info.resolution, 0.5);
        assert_eq!(msg.info.origin.position.x, -0.75);
        assert_eq!(msg.info.origin.position.y, -0.5);
        assert_eq!(msg.header.frame_id, "base_link");
    }
}
