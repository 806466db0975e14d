//! World files: round trips, the repository's example worlds, and rejected files.

use proptest::prelude::*;
use vern_sim::{Object, Scenario, SimError, World};

const EXAMPLE: &str = r#"{"version": 1, "name": "grass-gap", "start": [0.0, 0.0, 0.0], "goal": [12.0, 0.0],
 "objects": [
   {"kind": "tree", "at": [5.0, 1.6], "trunk_radius": 0.25, "canopy_radius": 1.5, "height": 6.0},
   {"kind": "bush", "at": [7.0, -1.2], "radius": 0.6, "height": 0.4},
   {"kind": "grass", "density": "dense", "height": 1.0, "circle": {"at": [6.0, 0.0], "radius": 2.0}},
   {"kind": "grass", "density": "sparse", "height": 0.5, "polygon": [[0, 1], [3, 1], [3, 3]]},
   {"kind": "person", "at": [9.0, 2.0], "height": 1.7}]}"#;

#[test]
fn the_design_example_loads_and_round_trips() {
    let w = World::from_json(EXAMPLE).unwrap();
    assert_eq!(w.objects.len(), 5);
    assert_eq!(w.name, "grass-gap");
    assert!(matches!(w.objects[4], Object::Person(ref p) if p.radius == 0.25));
    let again = World::from_json(&w.to_json()).unwrap();
    assert_eq!(again, w);
}

#[test]
fn generated_scenarios_round_trip() {
    for s in Scenario::ALL {
        for seed in 0..5 {
            let w = s.generate(seed);
            assert_eq!(World::from_json(&w.to_json()).unwrap(), w, "{s} {seed}");
        }
    }
}

#[test]
fn the_repository_worlds_load() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let w = World::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!w.objects.is_empty());
            n += 1;
        }
    }
    assert!(n >= 3, "{n} worlds");
}

#[test]
fn save_and_load_a_file() {
    let dir = std::env::temp_dir().join(format!("vern-sim-world-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("w.json");
    let w = Scenario::DenseGrassTreesPerson.generate(4);
    w.save(&path).unwrap();
    assert_eq!(World::load(&path).unwrap(), w);
    assert!(matches!(
        World::load(dir.join("missing.json")),
        Err(SimError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Replaces the first `from` in the example by `to` and returns the error's text.
fn broken(from: &str, to: &str) -> String {
    assert!(EXAMPLE.contains(from), "{from}");
    World::from_json(&EXAMPLE.replacen(from, to, 1))
        .unwrap_err()
        .to_string()
}

#[test]
fn malformed_files_name_the_object_and_the_field() {
    let cases = [
        (
            r#""radius": 0.6"#,
            r#""radius": -0.6"#,
            "objects[1] (bush): radius: must be > 0, got -0.6",
        ),
        (
            r#""canopy_radius": 1.5"#,
            r#""canopy_radius": 0.1"#,
            "objects[0] (tree): canopy_radius: must be at least trunk_radius (0.25), got 0.1",
        ),
        (
            r#""height": 6.0"#,
            r#""height": "tall""#,
            "objects[0] (tree): height: must be a number, got a string",
        ),
        (
            r#""kind": "person""#,
            r#""kind": "robot""#,
            "objects[4]: kind: unknown kind \"robot\"",
        ),
        (
            r#""density": "dense""#,
            r#""density": "thick""#,
            "objects[2] (grass): density: must be \"sparse\" or \"dense\"",
        ),
        (
            r#"[[0, 1], [3, 1], [3, 3]]"#,
            r#"[[0, 1], [3, 1]]"#,
            "objects[3] (grass): polygon: needs at least 3 vertices, got 2",
        ),
        (
            r#"[[0, 1], [3, 1], [3, 3]]"#,
            r#"[[0, 1], [1, 1], [2, 1]]"#,
            "objects[3] (grass): polygon: has no area",
        ),
        (
            r#""circle": {"at": [6.0, 0.0], "radius": 2.0}"#,
            r#""circle": {"at": [6.0], "radius": 2.0}"#,
            "objects[2] (grass): circle.at: must be an array of 2 numbers",
        ),
        (
            r#""circle": {"at": [6.0, 0.0], "radius": 2.0}"#,
            r#""circle": {"at": [6.0, 0.0], "radius": 2.0}, "polygon": [[0, 0], [1, 0], [0, 1]]"#,
            "objects[2] (grass): circle/ellipse/polygon: exactly one shape is needed, got 2",
        ),
        (
            r#""height": 0.4}"#,
            r#""height": 0.4, "raduis": 1}"#,
            "objects[1] (bush): raduis: unknown field",
        ),
        (
            r#""height": 0.4}"#,
            r#""height": 1.4}"#,
            "objects[1] (bush): height: must lie in [0.1, 0.5], got 1.4",
        ),
        (
            r#""version": 1"#,
            r#""version": 2"#,
            "version: this crate reads version 1",
        ),
        (
            r#""goal": [12.0, 0.0]"#,
            r#""goal": [5.0, 1.6]"#,
            "objects[0] (tree): at: the goal lies inside this object",
        ),
        (
            r#""start": [0.0, 0.0, 0.0]"#,
            r#""start": [0.0, 0.0]"#,
            "start: must be an array of 3 numbers",
        ),
    ];
    for (from, to, want) in cases {
        let got = broken(from, to);
        assert!(got.contains(want), "{to}\n  got:  {got}\n  want: {want}");
    }
}

#[test]
fn not_json_is_an_error_with_a_position() {
    let truncated = &EXAMPLE[..EXAMPLE.len() / 2];
    match World::from_json(truncated) {
        Err(SimError::Json { line, .. }) => assert!(line >= 2),
        other => panic!("{other:?}"),
    }
    assert!(matches!(World::from_json(""), Err(SimError::Json { .. })));
    assert!(matches!(
        World::from_json("[1, 2]"),
        Err(SimError::WorldField { .. })
    ));
    assert!(matches!(
        World::from_json("\u{0}\u{1}binary"),
        Err(SimError::Json { .. })
    ));
}

proptest! {
    #[test]
    fn any_text_is_parsed_or_rejected_without_panic(s in ".{0,200}") {
        let _ = World::from_json(&s);
    }

    #[test]
    fn mutated_example_never_panics(cut in 0usize..600, byte in 0u8..128) {
        let mut b = EXAMPLE.as_bytes().to_vec();
        let i = cut % b.len();
        b[i] = byte;
        if let Ok(s) = String::from_utf8(b)
            && let Ok(w) = World::from_json(&s) {
                // What loads also round trips.
                prop_assert_eq!(World::from_json(&w.to_json()).unwrap(), w);
            }
    }
}

fn one_object(object: &str) -> String {
    format!(
        r#"{{"version": 1, "name": "x", "start": [0, 0, 0], "goal": [10, 0], "objects": [{object}]}}"#
    )
}

fn field_error(text: &str) -> (Option<usize>, String, String) {
    match World::from_json(text) {
        Err(SimError::WorldField {
            object,
            field,
            reason,
            ..
        }) => (object, field, reason),
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn a_polygon_whose_area_overflows_to_nan_is_refused_naming_the_object() {
    let (object, field, _) = field_error(&one_object(
        r#"{"kind": "grass", "density": "dense", "height": 1.0,
            "polygon": [[1e200, 1e200], [2e200, 2e200], [3e200, 3e200]]}"#,
    ));
    assert_eq!((object, field.as_str()), (Some(0), "polygon[0]"));
    // Within the coordinate bound, a degenerate polygon is still refused for its area.
    let (object, field, reason) = field_error(&one_object(
        r#"{"kind": "grass", "density": "dense", "height": 1.0,
            "polygon": [[1, 1], [2, 2], [3, 3]]}"#,
    ));
    assert_eq!((object, field.as_str()), (Some(0), "polygon"));
    assert!(reason.contains("no area"), "{reason}");
}

#[test]
fn coordinates_radii_and_counts_beyond_their_bounds_are_refused() {
    let (_, field, reason) = field_error(&one_object(
        r#"{"kind": "bush", "at": [3e5, 0], "radius": 0.3, "height": 0.3}"#,
    ));
    assert_eq!(field, "at");
    assert!(reason.contains("within"), "{reason}");
    let (_, field, _) = field_error(&one_object(
        r#"{"kind": "bush", "at": [3, 3], "radius": 1e5, "height": 0.3}"#,
    ));
    assert_eq!(field, "radius");
    let (_, field, _) = field_error(&one_object(
        r#"{"kind": "grass", "density": "sparse", "height": 0.5, "ellipse": {"at": [3, 3], "radii": [1, 1e9]}}"#,
    ));
    assert_eq!(field, "ellipse.radii");
    let (_, field, _) = field_error(
        r#"{"version": 1, "name": "x", "start": [0, 0, 0], "goal": [2e4, 0], "objects": []}"#,
    );
    assert_eq!(field, "goal");
    let bushes = vec![r#"{"kind": "bush", "at": [3, 3], "radius": 0.3, "height": 0.3}"#; 10_001];
    let (object, field, _) = field_error(&one_object(&bushes.join(",")));
    assert_eq!((object, field.as_str()), (None, "objects"));
}

/// A world built in code is not bounded by the file's checks; its picture still draws only
/// what falls in the frame (a disc of 1e5 m is no slower than the frame).
#[test]
fn the_picture_of_a_huge_far_object_draws_only_the_frame() {
    let mut w = World::from_json(EXAMPLE).unwrap();
    w.objects.push(Object::Bush(vern_sim::Bush {
        at: [3e5, 0.0],
        radius: 1e5,
        height: 0.3,
    }));
    w.objects.push(Object::Bush(vern_sim::Bush {
        at: [6.0, 0.0],
        radius: 1e5,
        height: 0.3,
    }));
    let img = vern_sim::TopView::default().render(&w, &[]);
    assert!(img.width() <= 8000 && img.height() <= 8000);
}
