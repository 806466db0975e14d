//! PythonRobotics' DWA scenario (Atsushi Sakai's `dynamic_window_approach.py`), the peer our
//! planner is compared with: its obstacle points in its world frame, m. The robot starts at
//! the origin facing `pi / 8`, the goal is `(10, 10)`.

/// The scenario's obstacle points `(x, y)`, m, in the order the peer lists them.
pub const PYTHONROBOTICS_OBSTACLES: [(f64, f64); 15] = [
    (-1.0, -1.0),
    (0.0, 2.0),
    (4.0, 2.0),
    (5.0, 4.0),
    (5.0, 5.0),
    (5.0, 6.0),
    (5.0, 9.0),
    (8.0, 9.0),
    (7.0, 9.0),
    (8.0, 10.0),
    (9.0, 11.0),
    (12.0, 13.0),
    (12.0, 12.0),
    (15.0, 15.0),
    (13.0, 13.0),
];
