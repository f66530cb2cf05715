//! Every parameter of the node, its type, default and range, and validation of what the
//! command line and parameter files set into one [`NodeConfig`]. Sources apply in ROS order:
//! parameter files (in order; within a file, `/**` entries then entries naming this node), then
//! `-p` overrides. An unknown name, a wrong type or a value out of range is an error naming it.

use std::collections::{BTreeMap, BTreeSet};

use serde_yaml_ng::Value;

use crate::ros_args::RosArgs;

mod file;
mod table;
mod values;
use file::file_params;
pub use table::*;
pub use values::*;

/// A node's fully qualified name: its namespace and name (`/ns/name`, `/name` in the root).
pub fn fully_qualified(namespace: &str, name: &str) -> String {
    format!("{}/{name}", namespace.trim_end_matches('/'))
}

/// The validated configuration of one node.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NodeConfig {
    pub node_name: String,
    pub namespace: String,
    /// The start-up parameters' values.
    #[serde(flatten)]
    pub startup: Startup,
    /// The run-time parameters' values at start-up.
    #[serde(flatten)]
    pub tunables: Tunables,
    /// ROS 2's built-in parameters' values at start-up.
    #[serde(flatten)]
    pub builtin: Builtin,
    /// Topic remaps after resolution (`from -> to`).
    pub remaps: Vec<(String, String)>,
    /// Every parameter's checked value, as the node declares it on the ROS graph.
    #[serde(skip)]
    pub values: BTreeMap<&'static str, Value>,
}

/// Resolves a topic name against the node: absolute stays, `~/x` is `<ns>/<node>/x`,
/// relative is `<ns>/x`.
pub fn resolve_topic(name: &str, namespace: &str, node: &str) -> String {
    let ns = namespace.trim_end_matches('/');
    if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{node}/{rest}")
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{ns}/{name}")
    }
}

impl NodeConfig {
    /// Applies the remaps to a resolved topic name.
    pub fn remap(&self, resolved: &str) -> String {
        self.remaps
            .iter()
            .find(|(from, _)| from == resolved)
            .map(|(_, to)| to.clone())
            .unwrap_or_else(|| resolved.to_string())
    }

    /// The model input as (width, height): what a JPEG may be decoded down to.
    pub fn input_size(&self) -> (usize, usize) {
        (self.startup.input_width, self.startup.input_height)
    }

    /// The node's fully qualified name, `/ns/name`.
    pub fn fully_qualified_name(&self) -> String {
        fully_qualified(&self.namespace, &self.node_name)
    }

    /// Resolved and remapped name of a topic as the node uses it.
    pub fn topic(&self, name: &str) -> String {
        self.remap(&resolve_topic(name, &self.namespace, &self.node_name))
    }

    /// The inputs' topics, resolved and remapped: `image_topics`, then `compressed_topics`.
    pub fn input_topics(&self) -> Vec<String> {
        let s = &self.startup;
        s.image_topics.iter().chain(&s.compressed_topics).map(|t| self.topic(t)).collect()
    }

    /// The resolved and remapped topic of input `input`'s private output `name` (`mask`,
    /// `alert`, ...), for inputs named `names` ([`input_names`]).
    pub fn output_topic(&self, names: &[String], input: usize, name: &str) -> String {
        self.topic(&output_name(names, input, name))
    }

    /// Validates what `args` set into a configuration.
    pub fn from_args(args: &RosArgs) -> Result<Self, ParamError> {
        let node_name = args.node_name.clone().unwrap_or_else(|| "smoke_seg_node".into());
        // `uav1`, `/uav1` and `//uav1/` (a launch file's `/$(var namespace)`) are one namespace.
        let namespace = format!("/{}", args.namespace.as_deref().unwrap_or_default().trim_matches('/'));
        let fq_name = format!("{}/{}", namespace.trim_end_matches('/'), node_name);
        let mut given = raw_values(args, &fq_name, &node_name)?;
        one_input_per_camera(&mut given)?;
        let values = given.values;
        let startup = Startup::from_values(&values);
        startup.check()?;
        let inputs: Vec<String> = startup.image_topics.iter().chain(&startup.compressed_topics).cloned().collect();
        input_names(&inputs, &startup.input_names)?;
        let tunables = Tunables::from_values(&values);
        tunables.check()?;
        let builtin = Builtin::from_values(&values);
        let remaps = args
            .remaps
            .iter()
            .map(|(a, b)| (resolve_topic(a, &namespace, &node_name), resolve_topic(b, &namespace, &node_name)))
            .collect();
        Ok(NodeConfig { node_name, namespace, startup, tunables, builtin, remaps, values })
    }
}

/// Every parameter's value, checked against its definition: the defaults, then each params
/// file (for this node: `fq_name` or `node_name`, or `/**`), then the `-p` overrides.
fn raw_values(args: &RosArgs, fq_name: &str, node_name: &str) -> Result<Values, ParamError> {
    let mut values: BTreeMap<&'static str, Value> = BTreeMap::new();
    let mut given: BTreeSet<&'static str> = BTreeSet::new();
    let known = || defs().map(|d| d.name).collect::<Vec<_>>().join(", ");
    let mut set = |name: &str, v: &Value, source: &str| -> Result<(), ParamError> {
        let def = def(name).ok_or_else(|| ParamError::Unknown {
            name: name.into(),
            origin: source.into(),
            known: known(),
        })?;
        let v = check(def, v, source)?;
        // A file that lists a default (launch_yaml's lists them all) leaves it a default.
        if source == "-p" || values.get(def.name).is_some_and(|d| source != "defaults" && *d != v) {
            given.insert(def.name);
        }
        values.insert(def.name, v);
        Ok(())
    };
    for def in defs() {
        let v: Value = serde_yaml_ng::from_str(&def.default.yaml())
            .map_err(|e| ParamError::Invalid { name: def.name.into(), message: e.to_string() })?;
        set(def.name, &v, "defaults")?;
    }
    for path in &args.params_files {
        for (name, v) in file_params(path, fq_name, node_name)? {
            set(&name, &v, &path.display().to_string())?;
        }
    }
    for (name, raw) in &args.params {
        // `-p name:=` is the empty string, as in ROS 2 (YAML would read it as null).
        let v: Value = match raw.trim() {
            "" => Value::String(String::new()),
            _ => serde_yaml_ng::from_str(raw).unwrap_or_else(|_| Value::String(raw.clone())),
        };
        set(name, &v, "-p")?;
    }
    Ok(Values { values, given })
}

/// Every parameter's checked value, and the names `-p` gave or a file gave another value than
/// the one before it.
struct Values {
    values: BTreeMap<&'static str, Value>,
    given: BTreeSet<&'static str>,
}

/// The camera inputs as one list: `compressed_topics` set while `image_topics` keeps its default
/// replaces that default (a driver publishing `image_raw` and `image_raw/compressed` is one
/// camera, taken once); a camera named in both lists is refused.
fn one_input_per_camera(v: &mut Values) -> Result<(), ParamError> {
    let compressed = Vec::<String>::from_param(v.values.get("compressed_topics").unwrap_or(&Value::Null));
    if !compressed.is_empty() && !v.given.contains("image_topics") {
        v.values.insert("image_topics", Value::Sequence(Vec::new()));
    }
    let raw = Vec::<String>::from_param(v.values.get("image_topics").unwrap_or(&Value::Null));
    if let Some(c) = compressed.iter().find(|c| raw.iter().any(|r| c.strip_suffix("/compressed") == Some(r.as_str()))) {
        return Err(ParamError::Invalid {
            name: "compressed_topics".into(),
            message: format!(
                "{c} is the compressed stream of the raw input {}: one camera, taken once; list it in image_topics or compressed_topics, not both",
                c.trim_end_matches("/compressed")
            ),
        });
    }
    Ok(())
}

/// The image-stream segments a camera topic ends with, which name no camera.
const STREAM_SEGMENTS: &[&str] =
    &["compressed", "image_raw", "image_rect", "image_rect_color", "image_color", "image_mono", "image"];

/// The name each input's outputs go under when there are several (one input: none is used):
/// `given` when it names every input, else each topic's last segment that is not an image
/// stream's (`front` for `/uav1/front/image_raw`), or `input<i>` for all when those clash.
pub fn input_names(topics: &[String], given: &[String]) -> Result<Vec<String>, ParamError> {
    let invalid = |message: String| ParamError::Invalid { name: "input_names".into(), message };
    let unique = |names: &[String]| names.iter().enumerate().all(|(i, n)| !names[..i].contains(n));
    if !given.is_empty() {
        if given.len() != topics.len() {
            return Err(invalid(format!("{} names for {} inputs ({})", given.len(), topics.len(), topics.join(", "))));
        }
        let token = |n: &String| {
            !n.is_empty()
                && !n.starts_with(|c: char| c.is_ascii_digit())
                && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        };
        if let Some(bad) = given.iter().find(|n| !token(n)) {
            return Err(invalid(format!(
                "{bad:?} is not a ROS name token (letters, digits, '_', not starting with a digit)"
            )));
        }
        if !unique(given) {
            return Err(invalid(format!("names repeat: {}", given.join(", "))));
        }
        return Ok(given.to_vec());
    }
    let derived: Vec<String> = topics
        .iter()
        .enumerate()
        .map(|(i, t)| {
            t.split('/')
                .rev()
                .find(|s| !s.is_empty() && !STREAM_SEGMENTS.contains(s) && !s.starts_with('~'))
                .map_or_else(|| format!("input{i}"), String::from)
        })
        .collect();
    Ok(if unique(&derived) { derived } else { (0..topics.len()).map(|i| format!("input{i}")).collect() })
}

/// The private output `name` (`mask`, `alert`, ...) of input `input`: `~/name` with one input,
/// `~/<input name>/name` with several.
pub fn output_name(names: &[String], input: usize, name: &str) -> String {
    match names.get(input) {
        Some(n) if names.len() > 1 => format!("~/{n}/{name}"),
        _ => format!("~/{name}"),
    }
}

/// The `camera_info` topic beside an image topic: `/cam/image_raw` and
/// `/cam/image_raw/compressed` both give `/cam/camera_info`.
pub fn camera_info_topic(image_topic: &str) -> String {
    let t = image_topic.strip_suffix("/compressed").unwrap_or(image_topic);
    match t.rsplit_once('/') {
        Some((parent, _)) => format!("{parent}/camera_info"),
        None => "camera_info".into(),
    }
}

#[cfg(test)]
mod tests;
