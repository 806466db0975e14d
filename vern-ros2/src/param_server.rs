//! The node's parameters as ROS 2's parameter services see them (`ros2 param list`, `get`,
//! `set`, `describe`), without the middleware: every parameter of [`Params`] under its dotted
//! name (`goal.timeout_s`), typed as ROS types it, and the few that may change while the node
//! runs. [`crate::node`] serves them on DDS.
//!
//! A value ROS has no type for (a tagged enum such as `navigator.body.footprint`, a list of
//! mappings such as `navigator.planner.critics`) is shown as a string of its YAML. Only the
//! parameters of [`RUNTIME`] may be set: the others shape the navigator, its memories and the
//! topics, and change only with a restart; a set of one of them is refused with that reason.
//!
//! # Examples
//! ```
//! use vern_ros2::param_server::{flatten, set};
//! use vern_ros2::params::Params;
//! use ros2_client::parameters::raw::{Parameter, ParameterType};
//! let p = Params::default();
//! let flat = flatten(&p);
//! let (_, v) = flat
//!     .iter()
//!     .find(|(n, _)| n == "goal.timeout_s")
//!     .ok_or("no goal.timeout_s")?;
//! assert_eq!((v.ptype, v.double_value), (ParameterType::DOUBLE, 30.0));
//! let mut value = v.clone();
//! value.double_value = 45.0;
//! let p = set(&p, &Parameter { name: "goal.timeout_s".into(), value })?;
//! assert_eq!(p.goal.timeout_s, 45.0);
//! # Ok::<(), String>(())
//! ```

use ros2_client::parameters::raw::{Parameter, ParameterDescriptor, ParameterType, ParameterValue};
use serde_yaml_ng::Value;

use crate::params::Params;

/// The parameters that may change while the node runs: limits the controller reads each
/// message or cycle. Every other one is read-only until a restart.
pub const RUNTIME: [&str; 10] = [
    "goal.max_distance_m",
    "goal.timeout_s",
    "goal.progress_m",
    "odom.max_jump_m",
    "odom.max_jump_rad",
    "logs.repeat_s",
    "rates.image_stale_after_s",
    "camera.info_tolerance",
    "camera.info_settle_s",
    "tf.tolerance_s",
];

fn value(ptype: u8) -> ParameterValue {
    ParameterValue {
        ptype,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: Vec::new(),
        bool_array: Vec::new(),
        int_array: Vec::new(),
        double_array: Vec::new(),
        string_array: Vec::new(),
    }
}

fn yaml_text(v: &Value) -> String {
    serde_yaml_ng::to_string(v)
        .unwrap_or_default()
        .trim_end()
        .to_owned()
}

/// A YAML value as ROS types it.
fn typed(v: &Value) -> ParameterValue {
    let seq_of = |s: &[Value], test: fn(&Value) -> bool| !s.is_empty() && s.iter().all(test);
    match v {
        Value::Null => value(ParameterType::NOT_SET),
        Value::Bool(b) => ParameterValue {
            boolean_value: *b,
            ..value(ParameterType::BOOL)
        },
        Value::Number(n) if n.is_i64() || n.is_u64() => ParameterValue {
            int_value: n.as_i64().unwrap_or(i64::MAX),
            ..value(ParameterType::INTEGER)
        },
        Value::Number(n) => ParameterValue {
            double_value: n.as_f64().unwrap_or(f64::NAN),
            ..value(ParameterType::DOUBLE)
        },
        Value::String(s) => ParameterValue {
            string_value: s.clone(),
            ..value(ParameterType::STRING)
        },
        Value::Sequence(s) if seq_of(s, Value::is_bool) => ParameterValue {
            bool_array: s.iter().filter_map(Value::as_bool).collect(),
            ..value(ParameterType::BOOL_ARRAY)
        },
        Value::Sequence(s) if seq_of(s, |v| v.is_i64() || v.is_u64()) => ParameterValue {
            int_array: s.iter().filter_map(Value::as_i64).collect(),
            ..value(ParameterType::INTEGER_ARRAY)
        },
        Value::Sequence(s) if seq_of(s, Value::is_number) => ParameterValue {
            double_array: s.iter().filter_map(Value::as_f64).collect(),
            ..value(ParameterType::DOUBLE_ARRAY)
        },
        Value::Sequence(s) if seq_of(s, Value::is_string) => ParameterValue {
            string_array: s
                .iter()
                .filter_map(Value::as_str)
                .map(str::to_owned)
                .collect(),
            ..value(ParameterType::STRING_ARRAY)
        },
        // An empty list, a list of mappings, a tagged enum: its YAML.
        other => ParameterValue {
            string_value: yaml_text(other),
            ..value(ParameterType::STRING)
        },
    }
}

fn walk(prefix: &str, v: &Value, out: &mut Vec<(String, ParameterValue)>) {
    match v {
        Value::Mapping(m) if !m.is_empty() => {
            for (k, v) in m {
                let key = k.as_str().map_or_else(|| yaml_text(k), str::to_owned);
                let name = if prefix.is_empty() {
                    key
                } else {
                    format!("{prefix}.{key}")
                };
                walk(&name, v, out);
            }
        }
        other => out.push((prefix.to_owned(), typed(other))),
    }
}

/// Every parameter under its dotted name, as ROS types it, sorted by name.
pub fn flatten(params: &Params) -> Vec<(String, ParameterValue)> {
    let mut out = Vec::new();
    if let Ok(v) = serde_yaml_ng::to_value(params) {
        walk("", &v, &mut out);
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// The names `ros2 param list` asks for: those under one of `prefixes` (every name with
/// none), and at most `depth` dots deeper than the prefix (any depth with 0); with the
/// prefixes that hold them.
pub fn list(
    flat: &[(String, ParameterValue)],
    prefixes: &[String],
    depth: u64,
) -> (Vec<String>, Vec<String>) {
    let mut names = Vec::new();
    let mut holding: Vec<String> = Vec::new();
    for (name, _) in flat {
        let under = if prefixes.is_empty() {
            Some("")
        } else {
            prefixes
                .iter()
                .map(String::as_str)
                .find(|p| name.strip_prefix(*p).is_some_and(|r| r.starts_with('.')))
        };
        let Some(prefix) = under else { continue };
        let rest = name[prefix.len()..].trim_start_matches('.');
        let dots = rest.matches('.').count() as u64;
        if depth == 0 || dots < depth {
            names.push(name.clone());
            if let Some((head, _)) = name.rsplit_once('.')
                && !holding.iter().any(|h| h == head)
            {
                holding.push(head.to_owned());
            }
        }
    }
    (names, holding)
}

/// The values of `names`, NOT_SET for a name the node has not.
pub fn get(flat: &[(String, ParameterValue)], names: &[String]) -> Vec<ParameterValue> {
    names
        .iter()
        .map(
            |n| match flat.binary_search_by(|(k, _)| k.as_str().cmp(n)) {
                Ok(i) => flat[i].1.clone(),
                Err(_) => value(ParameterType::NOT_SET),
            },
        )
        .collect()
}

/// The descriptors of `names`: their type, and read-only unless in [`RUNTIME`].
pub fn describe(flat: &[(String, ParameterValue)], names: &[String]) -> Vec<ParameterDescriptor> {
    get(flat, names)
        .into_iter()
        .zip(names)
        .map(|(v, name)| {
            let runtime = RUNTIME.contains(&name.as_str());
            ParameterDescriptor {
                name: name.clone(),
                r#type: v.ptype,
                description: String::new(),
                additional_constraints: if runtime {
                    String::new()
                } else {
                    "set at start only (a parameter file, -p); the node refuses it at run time"
                        .into()
                },
                read_only: !runtime,
                dynamic_typing: false,
                floating_point_range: Vec::new(),
                integer_range: Vec::new(),
            }
        })
        .collect()
}

/// `params` with `parameter` set.
///
/// # Errors
/// The reason, as `SetParametersResult` carries it: a name the node has not, one not in
/// [`RUNTIME`], a value of another type (an integer is taken for a double), or one the
/// parameters' checks refuse.
pub fn set(params: &Params, parameter: &Parameter) -> Result<Params, String> {
    let flat = flatten(params);
    let name = parameter.name.as_str();
    let Ok(i) = flat.binary_search_by(|(k, _)| k.as_str().cmp(name)) else {
        return Err(format!("no parameter {name}"));
    };
    if !RUNTIME.contains(&name) {
        return Err(format!(
            "{name} is set at start only: it shapes the navigator, its memories or the topics; \
             restart the node with it in a parameter file or -p"
        ));
    }
    let v = &parameter.value;
    let yaml = match (flat[i].1.ptype, v.ptype) {
        (ParameterType::DOUBLE, ParameterType::DOUBLE) => Value::from(v.double_value),
        (ParameterType::DOUBLE, ParameterType::INTEGER) => Value::from(v.int_value as f64),
        (ParameterType::INTEGER, ParameterType::INTEGER) => Value::from(v.int_value),
        (ParameterType::BOOL, ParameterType::BOOL) => Value::from(v.boolean_value),
        (ParameterType::STRING, ParameterType::STRING) => Value::from(v.string_value.clone()),
        (want, got) => {
            return Err(format!("{name} is of ROS parameter type {want}, not {got}"));
        }
    };
    let layer = name.rsplit('.').fold(yaml, |v, key| {
        let mut m = serde_yaml_ng::Mapping::new();
        m.insert(Value::String(key.to_owned()), v);
        Value::Mapping(m)
    });
    params.layered(&[layer]).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn double(x: f64) -> ParameterValue {
        ParameterValue {
            double_value: x,
            ..value(ParameterType::DOUBLE)
        }
    }

    #[test]
    fn every_parameter_has_a_dotted_name_and_a_ros_type() {
        let flat = flatten(&Params::default());
        let find = |n: &str| flat.iter().find(|(k, _)| k == n).map(|(_, v)| v.clone());
        assert_eq!(find("rates.control_hz").unwrap().double_value, 10.0);
        assert_eq!(find("lidar.max_points").unwrap().int_value, 524_288);
        assert_eq!(find("logs.rosout").unwrap().ptype, ParameterType::BOOL);
        assert_eq!(find("topics.points").unwrap().string_value, "points");
        assert_eq!(find("lidar.mount").unwrap().ptype, ParameterType::NOT_SET);
        let sensor = find("navigator.slices.lidar.sensor").unwrap();
        assert_eq!(sensor.ptype, ParameterType::DOUBLE_ARRAY);
        assert!((sensor.double_array[2] - 0.9).abs() < 1e-6, "{sensor:?}");
        // A tagged enum is its YAML.
        let footprint = find("navigator.body.footprint").unwrap();
        assert!(footprint.string_value.contains("rect"), "{footprint:?}");
        // Every runtime parameter is one of them.
        assert!(RUNTIME.iter().all(|r| find(r).is_some()));
        assert!(flat.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn list_and_get_answer_as_ros2_param_asks() {
        let flat = flatten(&Params::default());
        let (all, _) = list(&flat, &[], 0);
        assert_eq!(all.len(), flat.len());
        let (goal, holding) = list(&flat, &["goal".into()], 1);
        assert_eq!(
            goal,
            ["goal.max_distance_m", "goal.progress_m", "goal.timeout_s"]
        );
        assert_eq!(holding, ["goal"]);
        let values = get(&flat, &["goal.timeout_s".into(), "no.such".into()]);
        assert_eq!(values[0].double_value, 30.0);
        assert_eq!(values[1].ptype, ParameterType::NOT_SET);
        let d = describe(&flat, &["goal.timeout_s".into(), "rates.control_hz".into()]);
        assert!(!d[0].read_only && d[1].read_only);
    }

    #[test]
    fn only_runtime_parameters_of_the_right_type_and_range_are_set() {
        let p = Params::default();
        let set_to = |name: &str, value: ParameterValue| {
            set(
                &p,
                &Parameter {
                    name: name.into(),
                    value,
                },
            )
        };
        assert_eq!(
            set_to("goal.timeout_s", double(60.0))
                .unwrap()
                .goal
                .timeout_s,
            60.0
        );
        let int = ParameterValue {
            int_value: 20,
            ..value(ParameterType::INTEGER)
        };
        assert_eq!(set_to("goal.timeout_s", int).unwrap().goal.timeout_s, 20.0);
        let e = set_to("rates.control_hz", double(20.0)).unwrap_err();
        assert!(e.contains("start only"), "{e}");
        let e = set_to("goal.timeout_s", value(ParameterType::STRING)).unwrap_err();
        assert!(e.contains("type"), "{e}");
        let e = set_to("goal.timeout_s", double(-1.0)).unwrap_err();
        assert!(e.contains("goal.timeout_s"), "{e}");
        assert!(
            set_to("no.such", double(1.0))
                .unwrap_err()
                .contains("no parameter")
        );
    }
}
