//! World files: JSON in, JSON out, with errors that name the object and the field.

use std::path::Path;

use serde_json::{Map, Value, json};
use vern_core::{Point2, Pose2};

use crate::error::{Result, SimError};
use crate::geometry::Shape;
use crate::world::{Bush, Grass, GrassDensity, Object, Person, Tree, World};

/// The world-file version this crate reads and writes.
pub const WORLD_VERSION: u64 = 1;

/// The largest coordinate of a world file, m: every position (start, goal, object centres,
/// polygon vertices) lies within 10 km of the origin.
pub const MAX_COORDINATE: f64 = 1.0e4;
/// The largest radius or height in a world file, m.
pub const MAX_SIZE: f64 = 100.0;
/// The most objects a world file may hold.
pub const MAX_OBJECTS: usize = 10_000;
/// The most vertices a grass polygon may have.
pub const MAX_VERTICES: usize = 10_000;
/// The largest world file read, bytes.
pub const MAX_WORLD_BYTES: u64 = 64 << 20;

/// Where in the file a field is: the object (if any) and its kind.
#[derive(Clone, Copy)]
struct At<'a> {
    object: Option<usize>,
    kind: Option<&'a str>,
}

impl At<'_> {
    fn err(&self, field: &str, reason: impl Into<String>) -> SimError {
        SimError::WorldField {
            object: self.object,
            kind: self.kind.map(str::to_owned),
            field: field.to_owned(),
            reason: reason.into(),
        }
    }

    fn number(&self, obj: &Map<String, Value>, field: &str) -> Result<Option<f64>> {
        match obj.get(field) {
            None => Ok(None),
            Some(Value::Number(n)) => match n.as_f64() {
                Some(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(self.err(field, "must be a finite number")),
            },
            Some(other) => {
                Err(self.err(field, format!("must be a number, got {}", type_of(other))))
            }
        }
    }

    fn required(&self, obj: &Map<String, Value>, field: &str) -> Result<f64> {
        self.number(obj, field)?
            .ok_or_else(|| self.err(field, "missing (a number)"))
    }

    /// A radius or height: in `(0, MAX_SIZE]`.
    fn positive(&self, obj: &Map<String, Value>, field: &str) -> Result<f64> {
        let v = self.required(obj, field)?;
        if v > 0.0 && v <= MAX_SIZE {
            Ok(v)
        } else if v > 0.0 {
            Err(self.err(field, format!("must be at most {MAX_SIZE} m, got {v:e}")))
        } else {
            Err(self.err(field, format!("must be > 0, got {v}")))
        }
    }

    /// A position `[x, y]`, each within `MAX_COORDINATE` of the origin.
    fn point(&self, v: Option<&Value>, field: &str) -> Result<[f64; 2]> {
        let p = self.array::<2>(v, field)?;
        self.within(field, &p)?;
        Ok(p)
    }

    fn within(&self, field: &str, p: &[f64]) -> Result<()> {
        match p.iter().find(|v| v.abs() > MAX_COORDINATE) {
            Some(v) => Err(self.err(
                field,
                format!("must lie within {MAX_COORDINATE} m of the origin, got {v:e}"),
            )),
            None => Ok(()),
        }
    }

    fn in_range(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(field, format!("must lie in [{lo}, {hi}], got {v}")))
        }
    }

    fn array<const N: usize>(&self, v: Option<&Value>, field: &str) -> Result<[f64; N]> {
        let v = v.ok_or_else(|| self.err(field, format!("missing (an array of {N} numbers)")))?;
        let arr = v
            .as_array()
            .filter(|a| a.len() == N)
            .ok_or_else(|| self.err(field, format!("must be an array of {N} numbers")))?;
        let mut out = [0.0; N];
        for (o, x) in out.iter_mut().zip(arr) {
            *o = x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                self.err(field, format!("must be an array of {N} finite numbers"))
            })?;
        }
        Ok(out)
    }

    fn object<'v>(&self, v: &'v Value, field: &str) -> Result<&'v Map<String, Value>> {
        v.as_object()
            .ok_or_else(|| self.err(field, format!("must be an object, got {}", type_of(v))))
    }

    fn only(&self, obj: &Map<String, Value>, allowed: &[&str], prefix: &str) -> Result<()> {
        match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
            Some(k) => Err(self.err(
                &format!("{prefix}{k}"),
                format!("unknown field (expected one of: {})", allowed.join(", ")),
            )),
            None => Ok(()),
        }
    }
}

fn type_of(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

impl World {
    /// Parses a world from JSON text and checks it.
    ///
    /// # Errors
    /// [`SimError::Json`] when the text is not JSON (with its line and column);
    /// [`SimError::WorldField`] naming the object and the field when a field is missing, of
    /// the wrong type, unknown, out of range, or inconsistent (a canopy narrower than its
    /// trunk, a polygon without area, a start inside a tree), or beyond the bounds
    /// ([`MAX_COORDINATE`], [`MAX_SIZE`], [`MAX_OBJECTS`], [`MAX_VERTICES`]).
    ///
    /// # Examples
    /// ```
    /// let w = vern_sim::World::from_json(r#"{"version": 1, "name": "one-tree",
    ///     "start": [0, 0, 0], "goal": [10, 0],
    ///     "objects": [{"kind": "tree", "at": [5, 0], "trunk_radius": 0.3,
    ///                  "canopy_radius": 2, "height": 6}]}"#)?;
    /// assert_eq!(w.objects.len(), 1);
    /// let bad = vern_sim::World::from_json(r#"{"version": 1, "name": "x", "start": [0, 0, 0],
    ///     "goal": [1, 0], "objects": [{"kind": "bush", "at": [5, 0], "height": 0.3}]}"#);
    /// assert_eq!(bad.unwrap_err().to_string(),
    ///     "world file: objects[0] (bush): radius: missing (a number)");
    /// # Ok::<(), vern_sim::SimError>(())
    /// ```
    pub fn from_json(text: &str) -> Result<World> {
        let value: Value = serde_json::from_str(text).map_err(|e| SimError::Json {
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let top = At {
            object: None,
            kind: None,
        };
        let root = top.object(&value, "(root)")?;
        top.only(
            root,
            &[
                "version",
                "name",
                "start",
                "goal",
                "objects",
                "look_seed",
                "sway",
                "season",
            ],
            "",
        )?;
        match root.get("version") {
            Some(Value::Number(n)) if n.as_u64() == Some(WORLD_VERSION) => {}
            Some(v) => {
                return Err(top.err(
                    "version",
                    format!("this crate reads version {WORLD_VERSION}, got {v}"),
                ));
            }
            None => return Err(top.err("version", "missing (the number 1)")),
        }
        let name = match root.get("name") {
            Some(Value::String(s)) => s.clone(),
            Some(v) => return Err(top.err("name", format!("must be a string, got {}", type_of(v)))),
            None => return Err(top.err("name", "missing (a string)")),
        };
        let s = top.array::<3>(root.get("start"), "start")?;
        top.within("start", &s[..2])?;
        let g = top.point(root.get("goal"), "goal")?;
        let look_seed = match root.get("look_seed") {
            None => 0,
            Some(v) => v
                .as_u64()
                .ok_or_else(|| top.err("look_seed", "must be a non-negative integer"))?,
        };
        let sway = match root.get("sway") {
            None => World::DEFAULT_SWAY,
            Some(v) => match v.as_f64() {
                Some(x) if (0.0..=World::MAX_SWAY).contains(&x) => x,
                _ => {
                    return Err(top.err(
                        "sway",
                        format!("must be a number in [0, {}] m", World::MAX_SWAY),
                    ));
                }
            },
        };
        let season = match root.get("season") {
            None => crate::Season::Summer,
            Some(Value::String(s)) => s.parse().map_err(|e: String| top.err("season", e))?,
            Some(v) => {
                return Err(top.err(
                    "season",
                    format!("must be a string (summer, autumn), got {}", type_of(v)),
                ));
            }
        };
        let list = match root.get("objects") {
            Some(Value::Array(a)) => a,
            Some(v) => {
                return Err(top.err("objects", format!("must be an array, got {}", type_of(v))));
            }
            None => return Err(top.err("objects", "missing (an array)")),
        };
        if list.len() > MAX_OBJECTS {
            return Err(top.err(
                "objects",
                format!("at most {MAX_OBJECTS} objects, got {}", list.len()),
            ));
        }
        let mut objects = Vec::with_capacity(list.len());
        for (i, v) in list.iter().enumerate() {
            objects.push(parse_object(i, v)?);
        }
        let world = World {
            name,
            start: Pose2::new(s[0], s[1], s[2]),
            goal: Point2::new(g[0], g[1]),
            objects,
            look_seed,
            sway,
            season,
        };
        check_consistency(&world)?;
        Ok(world)
    }

    /// The world as JSON text (pretty-printed), in the form [`World::from_json`] reads.
    /// Optional fields are written out, so a round trip is exact.
    pub fn to_json(&self) -> String {
        let objects: Vec<Value> = self.objects.iter().map(object_json).collect();
        let v = json!({
            "version": WORLD_VERSION,
            "name": self.name,
            "start": [self.start.x, self.start.y, self.start.yaw],
            "goal": [self.goal.x, self.goal.y],
            "look_seed": self.look_seed,
            "sway": self.sway,
            "season": self.season.name(),
            "objects": objects,
        });
        // Serialising a Value built of finite numbers and strings cannot fail.
        serde_json::to_string_pretty(&v).unwrap_or_default()
    }

    /// Reads and checks a world file.
    ///
    /// # Errors
    /// [`SimError::Io`] when the file cannot be read; otherwise as [`World::from_json`].
    pub fn load(path: impl AsRef<Path>) -> Result<World> {
        let path = path.as_ref();
        use std::io::Read;
        let io = |source| SimError::Io {
            path: path.to_owned(),
            source,
        };
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(MAX_WORLD_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(io)?;
        if text.len() as u64 > MAX_WORLD_BYTES {
            let top = At {
                object: None,
                kind: None,
            };
            return Err(top.err(
                "(file)",
                format!("more than {MAX_WORLD_BYTES} bytes; a world file holds at most {MAX_OBJECTS} objects"),
            ));
        }
        World::from_json(&text)
    }

    /// Writes the world to `path` as JSON.
    ///
    /// # Errors
    /// [`SimError::Io`] when the file cannot be written.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_json() + "\n").map_err(|source| SimError::Io {
            path: path.to_owned(),
            source,
        })
    }
}

fn parse_object(i: usize, v: &Value) -> Result<Object> {
    let at0 = At {
        object: Some(i),
        kind: None,
    };
    let obj = at0.object(v, "(object)")?;
    let kind = match obj.get("kind") {
        Some(Value::String(s)) => s.as_str(),
        Some(v) => return Err(at0.err("kind", format!("must be a string, got {}", type_of(v)))),
        None => return Err(at0.err("kind", "missing (tree, bush, grass or person)")),
    };
    let at = At {
        object: Some(i),
        kind: Some(kind),
    };
    match kind {
        "tree" => {
            at.only(
                obj,
                &[
                    "kind",
                    "at",
                    "trunk_radius",
                    "canopy_radius",
                    "height",
                    "canopy_base",
                ],
                "",
            )?;
            let centre = at.point(obj.get("at"), "at")?;
            let trunk_radius = at.positive(obj, "trunk_radius")?;
            let canopy_radius = at.positive(obj, "canopy_radius")?;
            let height = at.positive(obj, "height")?;
            if height <= 2.0 {
                return Err(at.err("height", format!("a tree is taller than 2 m, got {height}")));
            }
            if canopy_radius < trunk_radius {
                return Err(at.err(
                    "canopy_radius",
                    format!("must be at least trunk_radius ({trunk_radius}), got {canopy_radius}"),
                ));
            }
            let canopy_base = match at.number(obj, "canopy_base")? {
                Some(b) if b > 0.0 && b < height => b,
                Some(b) => {
                    return Err(at.err(
                        "canopy_base",
                        format!("must lie in (0, height = {height}), got {b}"),
                    ));
                }
                None => Tree::default_canopy_base(height),
            };
            Ok(Object::Tree(Tree {
                at: centre,
                trunk_radius,
                canopy_radius,
                height,
                canopy_base,
            }))
        }
        "bush" => {
            at.only(obj, &["kind", "at", "radius", "height"], "")?;
            let centre = at.point(obj.get("at"), "at")?;
            let radius = at.positive(obj, "radius")?;
            let height = at.required(obj, "height")?;
            let height = at.in_range("height", height, 0.1, 0.5)?;
            Ok(Object::Bush(Bush {
                at: centre,
                radius,
                height,
            }))
        }
        "person" => {
            at.only(obj, &["kind", "at", "height", "radius"], "")?;
            let centre = at.point(obj.get("at"), "at")?;
            let height = at.number(obj, "height")?.unwrap_or(1.7);
            let height = at.in_range("height", height, 1.0, 2.2)?;
            let radius = at.number(obj, "radius")?.unwrap_or(0.25);
            let radius = at.in_range("radius", radius, 0.1, 0.6)?;
            Ok(Object::Person(Person {
                at: centre,
                height,
                radius,
            }))
        }
        "grass" => {
            at.only(
                obj,
                &["kind", "density", "height", "circle", "ellipse", "polygon"],
                "",
            )?;
            let density = match obj.get("density") {
                Some(Value::String(s)) if s == "sparse" => GrassDensity::Sparse,
                Some(Value::String(s)) if s == "dense" => GrassDensity::Dense,
                Some(v) => {
                    return Err(at.err(
                        "density",
                        format!("must be \"sparse\" or \"dense\", got {v}"),
                    ));
                }
                None => return Err(at.err("density", "missing (\"sparse\" or \"dense\")")),
            };
            let height = at.required(obj, "height")?;
            let height = at.in_range("height", height, 0.3, 1.5)?;
            let given: Vec<&str> = ["circle", "ellipse", "polygon"]
                .into_iter()
                .filter(|k| obj.contains_key(*k))
                .collect();
            if given.len() != 1 {
                return Err(at.err(
                    "circle/ellipse/polygon",
                    format!("exactly one shape is needed, got {}", given.len()),
                ));
            }
            let shape = match given[0] {
                "circle" => {
                    let c = at.object(&obj["circle"], "circle")?;
                    at.only(c, &["at", "radius"], "circle.")?;
                    let centre = at.point(c.get("at"), "circle.at")?;
                    let radius = at
                        .positive(c, "radius")
                        .map_err(|_| at.err("circle.radius", "missing or not > 0"))?;
                    Shape::Circle { at: centre, radius }
                }
                "ellipse" => {
                    let e = at.object(&obj["ellipse"], "ellipse")?;
                    at.only(e, &["at", "radii", "yaw"], "ellipse.")?;
                    let centre = at.point(e.get("at"), "ellipse.at")?;
                    let radii = at.array::<2>(e.get("radii"), "ellipse.radii")?;
                    if radii.iter().any(|r| !(*r > 0.0 && *r <= MAX_SIZE)) {
                        return Err(at.err(
                            "ellipse.radii",
                            format!("both must be > 0 and at most {MAX_SIZE} m, got {radii:?}"),
                        ));
                    }
                    let yaw = at
                        .number(e, "yaw")
                        .map_err(|_| at.err("ellipse.yaw", "must be a finite number"))?
                        .unwrap_or(0.0);
                    Shape::Ellipse {
                        at: centre,
                        radii,
                        yaw,
                    }
                }
                _ => {
                    let list = obj["polygon"]
                        .as_array()
                        .ok_or_else(|| at.err("polygon", "must be an array of [x, y] vertices"))?;
                    if list.len() > MAX_VERTICES {
                        return Err(at.err(
                            "polygon",
                            format!("at most {MAX_VERTICES} vertices, got {}", list.len()),
                        ));
                    }
                    let mut pts = Vec::with_capacity(list.len());
                    for (k, p) in list.iter().enumerate() {
                        pts.push(at.point(Some(p), &format!("polygon[{k}]"))?);
                    }
                    if pts.len() < 3 {
                        return Err(at.err(
                            "polygon",
                            format!("needs at least 3 vertices, got {}", pts.len()),
                        ));
                    }
                    let shape = Shape::Polygon(pts);
                    // NaN comes from products that overflow.
                    let area = shape.area();
                    if area.is_nan() || area < 1e-6 {
                        return Err(at.err("polygon", "has no area (collinear vertices)"));
                    }
                    shape
                }
            };
            Ok(Object::Grass(Grass {
                density,
                height,
                shape,
            }))
        }
        other => Err(at0.err(
            "kind",
            format!("unknown kind \"{other}\" (expected tree, bush, grass or person)"),
        )),
    }
}

fn check_consistency(w: &World) -> Result<()> {
    let top = At {
        object: None,
        kind: None,
    };
    if w.start_goal_distance() < 1e-6 {
        return Err(top.err("goal", "must differ from the start"));
    }
    for (i, o) in w.objects.iter().enumerate() {
        if let Some((c, r)) = o.solid_footprint() {
            let at = At {
                object: Some(i),
                kind: Some(o.kind()),
            };
            if (w.start.x - c[0]).hypot(w.start.y - c[1]) <= r {
                return Err(at.err("at", "the start lies inside this object"));
            }
            if (w.goal.x - c[0]).hypot(w.goal.y - c[1]) <= r {
                return Err(at.err("at", "the goal lies inside this object"));
            }
        }
    }
    Ok(())
}

fn object_json(o: &Object) -> Value {
    match o {
        Object::Tree(t) => json!({
            "kind": "tree", "at": t.at, "trunk_radius": t.trunk_radius,
            "canopy_radius": t.canopy_radius, "height": t.height, "canopy_base": t.canopy_base,
        }),
        Object::Bush(b) => {
            json!({"kind": "bush", "at": b.at, "radius": b.radius, "height": b.height})
        }
        Object::Person(p) => {
            json!({"kind": "person", "at": p.at, "height": p.height, "radius": p.radius})
        }
        Object::Grass(g) => {
            let mut m = Map::new();
            m.insert("kind".into(), json!("grass"));
            m.insert("density".into(), json!(g.density.name()));
            m.insert("height".into(), json!(g.height));
            let (k, v) = match &g.shape {
                Shape::Circle { at, radius } => ("circle", json!({"at": at, "radius": radius})),
                Shape::Ellipse { at, radii, yaw } => {
                    ("ellipse", json!({"at": at, "radii": radii, "yaw": yaw}))
                }
                Shape::Polygon(p) => ("polygon", json!(p)),
            };
            m.insert(k.into(), v);
            Value::Object(m)
        }
    }
}
