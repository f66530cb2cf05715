//! Parameter files in the `ros__parameters` format (`--params-file`): the entries for this node.

use std::path::Path;

use serde_yaml_ng::Value;

use super::table::describe;
use super::values::ParamError;

/// Flattens nested maps into ROS dotted names (`a: {b: 1}` is `a.b`).
pub(super) fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Mapping(m) => {
            for (k, v) in m {
                let key = k.as_str().map(String::from).unwrap_or_else(|| describe(k));
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(&name, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

/// Parameters a file gives this node: `/**` first, then entries naming the node (`name`,
/// `/name` in the root namespace, `/ns/name`, `/**/name`).
pub(super) fn file_params(path: &Path, fq_name: &str, base: &str) -> Result<Vec<(String, Value)>, ParamError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| ParamError::File { path: path.into(), message: e.to_string() })?;
    let fmt = |message: String| ParamError::FileFormat { path: path.into(), message };
    let doc: Value = serde_yaml_ng::from_str(&text).map_err(|e| fmt(e.to_string()))?;
    let Value::Mapping(top) = doc else {
        return Err(fmt("the top level must map node names to {ros__parameters: ...}".into()));
    };
    let mut wildcard = Vec::new();
    let mut named = Vec::new();
    for (key, body) in &top {
        let key = key.as_str().unwrap_or_default();
        let matches_node = key == fq_name || key == base || key == format!("/**/{base}");
        if key != "/**" && !matches_node {
            continue;
        }
        let params = body.get("ros__parameters").ok_or_else(|| fmt(format!("entry '{key}' has no ros__parameters")))?;
        flatten("", params, if key == "/**" { &mut wildcard } else { &mut named });
    }
    wildcard.extend(named);
    Ok(wildcard)
}
