//! ROS 2's command line, as `ros2 run` and `launch_ros` pass it: everything between
//! `--ros-args` and `--` (or the end) is ROS's, the rest the node's own flags.
//!
//! Understood: `-r`/`--remap` (`__ns:=/ns`, `__node:=name` or `__name:=name`, and topic
//! remaps `from:=to`), `-p`/`--param name:=value` (the value read as YAML, as ROS reads it;
//! dotted names reach nested parameters), `--params-file FILE` (the `node_name:
//! ros__parameters:` layout, `/**` and namespaced selectors included), `--log-level
//! [name:=]LEVEL`, `-e`/`--enclave`, `--enable-rosout-logs`/`--disable-rosout-logs` (the
//! `logs.rosout` parameter) and the other `--enable-`/`--disable-` log switches, which the
//! node takes and ignores (its log goes to stderr). Anything else is an error naming it.
//!
//! Parameters are laid over the defaults in ROS's order: the files in the order given, then
//! the `-p` values in the order given, so a `-p` wins over every file.

use std::path::PathBuf;

use serde_yaml_ng::{Mapping, Value};

use crate::params::{Params, ParamsError};

/// Why a ROS command line is refused.
#[derive(Debug, thiserror::Error)]
pub enum RosArgsError {
    /// An argument that is not one of ROS's, or one missing its value.
    #[error("--ros-args: {0}")]
    Argument(String),
    /// A parameters file or value that is not YAML, names an unknown parameter, or is out
    /// of range.
    #[error(transparent)]
    Params(#[from] ParamsError),
}

/// The ROS arguments of a command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=`: the node's namespace.
    pub namespace: Option<String>,
    /// `-r __node:=` (or `__name:=`): the node's name.
    pub node_name: Option<String>,
    /// Topic remaps `from:=to`, in order.
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value`, in order.
    pub params: Vec<(String, String)>,
    /// `--params-file`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level`, as given (the node logs at info and warn).
    pub log_level: Option<String>,
    /// `-e`/`--enclave`, as given (the node's security enclave comes from
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE` or its name).
    pub enclave: Option<String>,
    /// `--enable-rosout-logs` (`Some(true)`) or `--disable-rosout-logs` (`Some(false)`),
    /// the last one given: sets `logs.rosout` over every parameter layer.
    pub rosout: Option<bool>,
}

impl RosArgs {
    /// Splits `args` (the program's name first, as `std::env::args` gives them) into the
    /// node's own arguments and the ROS ones.
    ///
    /// # Errors
    /// [`RosArgsError::Argument`] for an argument ROS does not define, or a flag without its
    /// value.
    ///
    /// # Examples
    /// ```
    /// use vern_ros2::ros_args::RosArgs;
    /// let args = ["vern-ros2", "--duration", "5", "--ros-args", "-r", "__node:=vern_left",
    ///     "-p", "rates.control_hz:=20", "--", "--print-params"];
    /// let (ours, ros) = RosArgs::split(args.map(String::from))?;
    /// assert_eq!(ours, ["vern-ros2", "--duration", "5", "--print-params"]);
    /// assert_eq!(ros.node_name.as_deref(), Some("vern_left"));
    /// assert_eq!(ros.params, [("rates.control_hz".to_owned(), "20".to_owned())]);
    /// # Ok::<(), vern_ros2::ros_args::RosArgsError>(())
    /// ```
    pub fn split(
        args: impl IntoIterator<Item = String>,
    ) -> Result<(Vec<String>, RosArgs), RosArgsError> {
        let mut ours = Vec::new();
        let mut ros = RosArgs::default();
        let mut args = args.into_iter();
        let bad = |s: String| RosArgsError::Argument(s);
        while let Some(a) = args.next() {
            if a != "--ros-args" {
                ours.push(a);
                continue;
            }
            while let Some(a) = args.next() {
                let mut value = |flag: &str| {
                    args.next()
                        .ok_or_else(|| bad(format!("{flag} needs a value")))
                };
                match a.as_str() {
                    "--" => break,
                    "--ros-args" => {}
                    "-r" | "--remap" => {
                        let rule = value(&a)?;
                        let (from, to) = rule
                            .split_once(":=")
                            .filter(|(f, t)| !f.is_empty() && !t.is_empty())
                            .ok_or_else(|| bad(format!("{a} {rule}: not from:=to")))?;
                        // A remap may be for one node only: `node:from:=to`.
                        let from = match from.split_once(':') {
                            Some((_node, f)) => f,
                            None => from,
                        };
                        match from {
                            "__ns" => ros.namespace = Some(to.to_owned()),
                            "__node" | "__name" => ros.node_name = Some(to.to_owned()),
                            _ => ros.remaps.push((from.to_owned(), to.to_owned())),
                        }
                    }
                    "-p" | "--param" => {
                        let rule = value(&a)?;
                        let (name, v) = rule
                            .split_once(":=")
                            .filter(|(n, _)| !n.is_empty())
                            .ok_or_else(|| bad(format!("{a} {rule}: not name:=value")))?;
                        ros.params.push((name.to_owned(), v.to_owned()));
                    }
                    "--params-file" => ros.params_files.push(PathBuf::from(value(&a)?)),
                    "--log-level" => ros.log_level = Some(value(&a)?),
                    "-e" | "--enclave" => ros.enclave = Some(value(&a)?),
                    "--enable-rosout-logs" => ros.rosout = Some(true),
                    "--disable-rosout-logs" => ros.rosout = Some(false),
                    "--enable-stdout-logs"
                    | "--disable-stdout-logs"
                    | "--enable-external-lib-logs"
                    | "--disable-external-lib-logs" => {}
                    other => {
                        return Err(bad(format!(
                            "{other:?} is not a ROS argument (-r, -p, --params-file, \
                             --log-level, -e and the log switches are)"
                        )));
                    }
                }
            }
        }
        Ok((ours, ros))
    }

    /// The node's parameters: the defaults of the preset, `params_file` (the node's own
    /// layout, as `--params` takes it) and these arguments laid over them in ROS's order:
    /// the parameters files (the sections that select this node: `/**`, its name, its
    /// namespaced name, `/**/` and its name), then the `-p` values. The last layer that names
    /// a `preset` picks the defaults everything is laid over. Then the node's name and
    /// namespace, and the topic remaps (a topic parameter equal to a remap's `from`, once
    /// resolved in the namespace, becomes its `to`). The result is checked as a parameters
    /// file is.
    ///
    /// # Errors
    /// [`RosArgsError::Params`] for a file that cannot be read or is not YAML, an unknown
    /// parameter (named), a value of the wrong type or range.
    pub fn apply(&self, params_file: Option<&std::path::Path>) -> Result<Params, RosArgsError> {
        let mut layers = Vec::new();
        if let Some(path) = params_file {
            let text = crate::params::read_params_file(path)?;
            layers.push(serde_yaml_ng::from_str::<Value>(&text).map_err(ParamsError::from)?);
        }
        let default_name = Params::default().node_name;
        let named = layers
            .first()
            .and_then(|l| l.get("node_name"))
            .and_then(Value::as_str)
            .map(str::to_owned);
        let node = self.node_name.clone().or(named).unwrap_or(default_name);
        let ns = self.namespace.as_deref().unwrap_or("/");
        for path in &self.params_files {
            let text = crate::params::read_params_file(path)?;
            layers.push(ros_sections(&text, ns, &node).map_err(ParamsError::from)?);
        }
        for (name, v) in &self.params {
            let value: Value = serde_yaml_ng::from_str(v).map_err(ParamsError::from)?;
            layers.push(dotted(name, value));
        }
        let preset = match layers.iter().rev().find_map(|l| l.get("preset")) {
            Some(p) => serde_yaml_ng::from_value(p.clone()).map_err(ParamsError::from)?,
            None => crate::params::Preset::default(),
        };
        let base = Params::preset(preset);
        let mut p = base.layered(&layers)?;
        if let Some(n) = &self.node_name {
            p.node_name = n.clone();
        }
        if let Some(n) = &self.namespace {
            p.namespace = n.clone();
        }
        if let Some(on) = self.rosout {
            p.logs.rosout = on;
        }
        let resolve = |name: &str| crate::params::resolve_name(ns, name);
        for (from, to) in &self.remaps {
            let (from, to) = (resolve(from), resolve(to));
            for t in p.topics.all_mut() {
                if resolve(t) == from {
                    t.clone_from(&to);
                }
            }
        }
        p.validate()?;
        Ok(p)
    }
}

/// `name` (dotted) holding `value`, as nested mappings.
fn dotted(name: &str, value: Value) -> Value {
    name.rsplit('.').fold(value, |v, key| {
        let mut m = Mapping::new();
        m.insert(Value::String(key.to_owned()), v);
        Value::Mapping(m)
    })
}

/// A mapping whose dotted keys (`rates.control_hz: 20`, as ROS files may write them) are
/// nested, recursively.
fn undot(v: Value) -> Value {
    match v {
        Value::Mapping(m) => {
            let mut out = Value::Mapping(Mapping::new());
            for (k, v) in m {
                let v = undot(v);
                let layer = match &k {
                    Value::String(s) if s.contains('.') => dotted(s, v),
                    _ => {
                        let mut one = Mapping::new();
                        one.insert(k, v);
                        Value::Mapping(one)
                    }
                };
                crate::params::overlay_value(&mut out, layer);
            }
            out
        }
        other => other,
    }
}

/// The parameters of a ROS parameters file that select node `node` in namespace `ns`, in the
/// file's order, merged.
fn ros_sections(text: &str, ns: &str, node: &str) -> Result<Value, serde_yaml_ng::Error> {
    let doc: Value = serde_yaml_ng::from_str(text)?;
    let full = if ns == "/" {
        format!("/{node}")
    } else {
        format!("{}/{node}", ns.trim_end_matches('/'))
    };
    let mut merged = Value::Mapping(Mapping::new());
    if let Value::Mapping(m) = doc {
        for (k, v) in m {
            let Value::String(selector) = k else { continue };
            let selects = selector == "/**"
                || selector == node
                || selector == full
                || selector == format!("/**/{node}")
                || selector.strip_prefix('/') == Some(full.trim_start_matches('/'));
            if !selects {
                continue;
            }
            if let Some(params) = v.get("ros__parameters") {
                crate::params::overlay_value(&mut merged, undot(params.clone()));
            }
        }
    }
    Ok(merged)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(args: &[&str]) -> Result<(Vec<String>, RosArgs), RosArgsError> {
        RosArgs::split(args.iter().map(|s| s.to_string()))
    }

    #[test]
    fn launch_ros_arguments_are_taken_and_the_rest_left_to_the_node() {
        let (ours, ros) = split(&[
            "vern-ros2",
            "--ros-args",
            "-r",
            "__node:=vern_front",
            "-r",
            "__ns:=/robot1",
            "--params-file",
            "/tmp/p.yaml",
            "-r",
            "points:=/velodyne_points",
            "--log-level",
            "debug",
            "--disable-stdout-logs",
        ])
        .unwrap();
        assert_eq!(ours, ["vern-ros2"]);
        assert_eq!(ros.node_name.as_deref(), Some("vern_front"));
        assert_eq!(ros.namespace.as_deref(), Some("/robot1"));
        assert_eq!(ros.params_files, [PathBuf::from("/tmp/p.yaml")]);
        assert_eq!(
            ros.remaps,
            [("points".to_owned(), "/velodyne_points".to_owned())]
        );
        assert_eq!(ros.rosout, None);
        // The rosout switches set logs.rosout over every layer, the last one winning.
        let (_, ros) = split(&[
            "x",
            "--ros-args",
            "--disable-rosout-logs",
            "-p",
            "logs.rosout:=true",
        ])
        .unwrap();
        assert_eq!(ros.rosout, Some(false));
        assert!(!ros.apply(None).unwrap().logs.rosout);
        let (_, ros) = split(&[
            "x",
            "--ros-args",
            "--disable-rosout-logs",
            "--enable-rosout-logs",
        ])
        .unwrap();
        assert!(ros.apply(None).unwrap().logs.rosout);
        for bad in [
            &["x", "--ros-args", "--frobnicate"][..],
            &["x", "--ros-args", "-p"],
            &["x", "--ros-args", "-r", "no_arrow"],
        ] {
            assert!(
                matches!(split(bad), Err(RosArgsError::Argument(_))),
                "{bad:?}"
            );
        }
    }

    /// `params/vern.yaml` is `--print-params --ros-layout`, and loads as the defaults.
    #[test]
    fn the_shipped_parameter_file_lists_every_default_and_loads_as_them() {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/params/vern.yaml");
        let text = std::fs::read_to_string(file).unwrap();
        let body: String = text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        let defaults = Params::default();
        assert_eq!(
            body,
            defaults.to_ros_yaml(),
            "rerun vern-ros2 --print-params --ros-layout"
        );
        let (_, ros) = split(&["x", "--ros-args", "--params-file", file]).unwrap();
        let mut p = ros.apply(None).unwrap();
        // The camera's mount goes through roll, pitch and yaw: equal to rounding.
        let (a, b) = (p.navigator.camera.pose(), defaults.navigator.camera.pose());
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
        p.navigator.camera = defaults.navigator.camera;
        assert_eq!(p, defaults);
    }

    #[test]
    fn the_shipped_nav2_layout_file_loads() {
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/config/vern_params.yaml");
        let (_, ros) = split(&["x", "--ros-args", "--params-file", file]).unwrap();
        let p = ros.apply(None).unwrap();
        assert_eq!(p.topics.image, "/camera/image_raw");
        assert_eq!(p.frames.base, "base_link");
        assert_eq!(p.rates.control_hz, 10.0);
        // Under another name, only the `/**` section applies.
        let (_, ros) = split(&[
            "x",
            "--ros-args",
            "--params-file",
            file,
            "-r",
            "__node:=other",
        ])
        .unwrap();
        assert_eq!(ros.apply(None).unwrap().topics.image, "image");
    }

    #[test]
    fn files_in_the_ros_layout_then_values_are_laid_over_the_defaults_in_ross_order() {
        let dir = std::env::temp_dir().join(format!("vern-rosargs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("nav2_params.yaml");
        std::fs::write(
            &file,
            "/**:\n  ros__parameters:\n    rates: {control_hz: 15}\n    goal.timeout_s: 40.0\n\
             controller_server:\n  ros__parameters:\n    rates: {control_hz: 99}\n\
             vern_front:\n  ros__parameters:\n    rates:\n      costmap_hz: 4.0\n",
        )
        .unwrap();
        let (_, ros) = split(&[
            "x",
            "--ros-args",
            "-p",
            "rates.control_hz:=12",
            "--params-file",
            file.to_str().unwrap(),
            "-r",
            "__node:=vern_front",
            "-r",
            "__ns:=/robot1",
            "-r",
            "odom:=odometry/filtered",
        ])
        .unwrap();
        let p = ros.apply(None).unwrap();
        // -p wins over the file; the file's `/**` and own sections apply, another node's not.
        assert_eq!(p.rates.control_hz, 12.0);
        assert_eq!(p.rates.costmap_hz, 4.0);
        assert_eq!(p.goal.timeout_s, 40.0);
        assert_eq!(p.node_name, "vern_front");
        // A relative remap target resolves in the namespace.
        assert_eq!(p.topics.odom, "/robot1/odometry/filtered");
        // The others resolve in the namespace; /tf is global, as tf2's is.
        let t = p.resolved_topics();
        assert_eq!(
            (t.points.as_str(), t.tf.as_str()),
            ("/robot1/points", "/tf")
        );
        // An unknown parameter is refused, named.
        let (_, ros) = split(&["x", "--ros-args", "-p", "rates.contrl_hz:=3"]).unwrap();
        let e = ros.apply(None).unwrap_err();
        assert!(e.to_string().contains("contrl_hz"), "{e}");
        // Nav2's files set use_sim_time for every node.
        let (_, ros) = split(&["x", "--ros-args", "-p", "use_sim_time:=false"]).unwrap();
        assert!(!ros.apply(None).unwrap().use_sim_time);
        let (_, ros) = split(&["x", "--ros-args", "-p", "use_sim_time:=true"]).unwrap();
        assert!(ros.apply(None).unwrap().use_sim_time);
        // A preset named in any layer picks the defaults the rest is laid over.
        let (_, ros) = split(&["x", "--ros-args", "-p", "preset:=dwa_baseline"]).unwrap();
        let p = ros.apply(None).unwrap();
        assert!(p.classifier.weights.is_none());
        assert_eq!(p.navigator, vern_nav::NavigatorConfig::dwa_baseline());
        // A value out of range is refused by the parameters' own checks.
        let (_, ros) = split(&["x", "--ros-args", "-p", "rates.control_hz:=-1"]).unwrap();
        assert!(ros.apply(None).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
