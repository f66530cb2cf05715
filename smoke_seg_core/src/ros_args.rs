//! The ROS 2 command line, parsed raw (validation happens in [`crate::params`]):
//! `--ros-args` sections with `-r/--remap from:=to` (including `__node:=` and `__ns:=`),
//! `-p/--param name:=value`, `--params-file FILE`, and the flags a launch system passes that
//! this node accepts (`--log-level`, see `smoke_seg_node::logging`) or ignores (`-e/--enclave`, `--disable-*`, `--enable-*`).
//! A `--` ends a section. Outside sections the node takes `--help`, `--version` and
//! `--print-params`.

use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArgError {
    #[error("{flag} needs a value")]
    MissingValue { flag: String },
    #[error("{flag} {value:?} is not of the form name:=value")]
    NotAssignment { flag: String, value: String },
    #[error("unknown argument {0:?} (ROS arguments go after --ros-args; see --help)")]
    Unknown(String),
}

/// Everything the command line said, in order of appearance.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    pub node_name: Option<String>,
    pub namespace: Option<String>,
    /// Topic remaps `from -> to`, in order.
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value` with the value's raw YAML text, in order.
    pub params: Vec<(String, String)>,
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL` and `--log-level NAME:=LEVEL`, in order (see `smoke_seg_node::logging`).
    pub log_levels: Vec<String>,
    pub help: bool,
    pub version: bool,
    pub print_params: bool,
    /// `--params-markdown`: print the parameter table as the README's Markdown and exit.
    pub params_markdown: bool,
}

fn assignment(flag: &str, value: Option<String>) -> Result<(String, String), ArgError> {
    let value = value.ok_or_else(|| ArgError::MissingValue { flag: flag.into() })?;
    match value.split_once(":=") {
        Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
        _ => Err(ArgError::NotAssignment { flag: flag.into(), value }),
    }
}

/// Parses the arguments after the program name.
pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<RosArgs, ArgError> {
    let mut out = RosArgs::default();
    let mut it = args.into_iter();
    let mut in_ros = false;
    while let Some(arg) = it.next() {
        if !in_ros {
            match arg.as_str() {
                "--ros-args" => in_ros = true,
                "-h" | "--help" => out.help = true,
                "-V" | "--version" => out.version = true,
                "--print-params" => out.print_params = true,
                "--params-markdown" => out.params_markdown = true,
                _ => return Err(ArgError::Unknown(arg)),
            }
            continue;
        }
        match arg.as_str() {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-r" | "--remap" => {
                let (from, to) = assignment(&arg, it.next())?;
                match from.as_str() {
                    "__node" | "__name" => out.node_name = Some(to),
                    "__ns" => out.namespace = Some(to),
                    _ => out.remaps.push((from, to)),
                }
            }
            "-p" | "--param" => out.params.push(assignment(&arg, it.next())?),
            "--params-file" => out
                .params_files
                .push(PathBuf::from(it.next().ok_or_else(|| ArgError::MissingValue { flag: arg.clone() })?)),
            "--log-level" => {
                out.log_levels.push(it.next().ok_or_else(|| ArgError::MissingValue { flag: arg.clone() })?)
            }
            "-e" | "--enclave" => {
                it.next().ok_or_else(|| ArgError::MissingValue { flag: arg.clone() })?;
            }
            a if a.starts_with("--disable-") || a.starts_with("--enable-") => {}
            _ => return Err(ArgError::Unknown(arg)),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn parses_a_launch_style_command_line() {
        let a = parse(args(
            "--ros-args -r __node:=detector -r __ns:=/uav1 -r /camera/image_raw:=/cam0/image -p threads:=4 \
             --param threshold:=0.6 --params-file p.yaml --log-level debug -e /enclave --disable-rosout-logs",
        ))
        .expect("parse");
        assert_eq!(a.node_name.as_deref(), Some("detector"));
        assert_eq!(a.namespace.as_deref(), Some("/uav1"));
        assert_eq!(a.remaps, vec![("/camera/image_raw".into(), "/cam0/image".into())]);
        assert_eq!(a.params, vec![("threads".into(), "4".into()), ("threshold".into(), "0.6".into())]);
        assert_eq!(a.params_files, vec![PathBuf::from("p.yaml")]);
        assert_eq!(a.log_levels, vec!["debug".to_string()]);
    }

    #[test]
    fn rejects_what_it_does_not_understand() {
        assert_eq!(parse(args("--threads 4")), Err(ArgError::Unknown("--threads".into())));
        assert!(matches!(parse(args("--ros-args -p threads")), Err(ArgError::NotAssignment { .. })));
        assert!(matches!(parse(args("--ros-args -p")), Err(ArgError::MissingValue { .. })));
        assert!(matches!(parse(args("--ros-args --bogus")), Err(ArgError::Unknown(_))));
        // `--` closes the section; flags after it are the node's own again
        assert!(parse(args("--ros-args -p a:=1 -- --print-params")).expect("parse").print_params);
    }
}
