//! The six `rcl_interfaces` parameter services of the node (`~/get_parameters`,
//! `~/get_parameter_types`, `~/set_parameters`, `~/set_parameters_atomically`,
//! `~/list_parameters`, `~/describe_parameters`), served here rather than by ros2-client's
//! spinner so that `describe` gives each parameter's description, range and read-only flag from
//! the parameter table. Values live in ros2-client's store (`Node::get_parameter` /
//! `set_parameter`, which checks them through [`crate::live_params`] and publishes
//! `/parameter_events`).

use anyhow::Result;
use ros2_client::dds::rustdds::mio1::{Interest, Registry, Token};
use ros2_client::parameters::{raw, ParameterValue};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest, GetParameterTypesResponse,
    GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse, ListParametersResult,
    SetParametersAtomicallyResponse, SetParametersRequest, SetParametersResponse,
};
use ros2_client::service::Server;
use ros2_client::Node;

use crate::dds::service;
use crate::live_params::LiveParams;
use smoke_seg_core::params::{spec, NodeConfig};

/// The node's parameter servers.
pub struct ParamServices {
    get: Server<GetParametersRequest, GetParametersResponse>,
    types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
    list: Server<ListParametersRequest, ListParametersResponse>,
    describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
}

/// `describe_parameters` of one name: the table's entry (`use_sim_time` too), or "unknown".
fn descriptor(name: &str, value: Option<&ParameterValue>) -> raw::ParameterDescriptor {
    let mut d = raw::ParameterDescriptor {
        name: name.to_string(),
        r#type: value.map_or(0, ParameterValue::to_parameter_type_raw),
        description: String::new(),
        additional_constraints: String::new(),
        read_only: false,
        dynamic_typing: false,
        floating_point_range: Vec::new(),
        integer_range: Vec::new(),
    };
    if let Some(s) = spec(name) {
        d.r#type = s.ros_type;
        d.description = s.description.to_string();
        d.read_only = s.read_only;
        let mut constraints = Vec::new();
        if !s.choices.is_empty() {
            constraints.push(format!("one of {}", s.choices.join(", ")));
        }
        if s.read_only {
            constraints.push("read-only while the node runs: set it at start-up".into());
        }
        d.additional_constraints = constraints.join("; ");
        d.integer_range = s
            .integer_range
            .map(|(a, b)| raw::IntegerRange { from_value: a, to_value: b, step: 0 })
            .into_iter()
            .collect();
        d.floating_point_range = s
            .floating_point_range
            .map(|(a, b)| raw::FloatingPointRange { from_value: a, to_value: b, step: 0.0 })
            .into_iter()
            .collect();
    }
    d
}

/// `list_parameters` as rclcpp answers it: with no prefixes, the names with fewer than `depth`
/// dots (0: any); else the names equal to a prefix or under `prefix.`.
fn list(names: Vec<String>, req: &ListParametersRequest) -> ListParametersResult {
    let shallow = |n: &str| req.depth == 0 || (n.matches('.').count() as u64) < req.depth;
    let under =
        |n: &str| req.prefixes.iter().any(|p| n == p || n.strip_prefix(p.as_str()).is_some_and(|r| r.starts_with('.')));
    let names: Vec<String> =
        names.into_iter().filter(|n| if req.prefixes.is_empty() { shallow(n) } else { under(n) }).collect();
    let mut prefixes: Vec<String> =
        names.iter().filter_map(|n| n.rsplit_once('.').map(|(p, _)| p.to_string())).collect();
    prefixes.dedup();
    ListParametersResult { names, prefixes }
}

fn result(r: Result<(), String>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult { successful: true, reason: String::new() },
        Err(reason) => raw::SetParametersResult { successful: false, reason },
    }
}

impl ParamServices {
    pub fn open(node: &mut Node, cfg: &NodeConfig) -> Result<Self> {
        Ok(ParamServices {
            get: service(node, cfg, "get_parameters", "rcl_interfaces", "GetParameters")?,
            types: service(node, cfg, "get_parameter_types", "rcl_interfaces", "GetParameterTypes")?,
            set: service(node, cfg, "set_parameters", "rcl_interfaces", "SetParameters")?,
            set_atomically: service(
                node,
                cfg,
                "set_parameters_atomically",
                "rcl_interfaces",
                "SetParametersAtomically",
            )?,
            list: service(node, cfg, "list_parameters", "rcl_interfaces", "ListParameters")?,
            describe: service(node, cfg, "describe_parameters", "rcl_interfaces", "DescribeParameters")?,
        })
    }

    /// Registers the servers with a poller, tokens `first..first + 6`.
    pub fn register(&mut self, r: &Registry, first: usize) -> std::io::Result<()> {
        r.register(&mut self.get, Token(first), Interest::READABLE)?;
        r.register(&mut self.types, Token(first + 1), Interest::READABLE)?;
        r.register(&mut self.set, Token(first + 2), Interest::READABLE)?;
        r.register(&mut self.set_atomically, Token(first + 3), Interest::READABLE)?;
        r.register(&mut self.list, Token(first + 4), Interest::READABLE)?;
        r.register(&mut self.describe, Token(first + 5), Interest::READABLE)
    }

    /// Answers every request waiting.
    pub fn serve(&self, node: &Node, live: &LiveParams) {
        let value = |n: &String| node.get_parameter(n).unwrap_or(ParameterValue::NotSet);
        use crate::dds::{sent, serve_requests};
        serve_requests(
            "get_parameters",
            || self.get.receive_request(),
            |(id, req)| {
                let values = req.names.iter().map(|n| value(n).into()).collect();
                sent("get_parameters", self.get.send_response(id, GetParametersResponse { values }));
            },
        );
        serve_requests(
            "get_parameter_types",
            || self.types.receive_request(),
            |(id, req)| {
                let values = req.names.iter().map(|n| ParameterValue::to_parameter_type_raw(&value(n))).collect();
                sent("get_parameter_types", self.types.send_response(id, GetParameterTypesResponse { values }));
            },
        );
        serve_requests(
            "set_parameters",
            || self.set.receive_request(),
            |(id, req)| {
                let results =
                    req.parameter.into_iter().map(|p| result(node.set_parameter(&p.name, p.value.into()))).collect();
                sent("set_parameters", self.set.send_response(id, SetParametersResponse { results }));
            },
        );
        serve_requests(
            "set_parameters_atomically",
            || self.set_atomically.receive_request(),
            |(id, req)| {
                let r = live.set_all_or_none(node, req.parameter);
                let response = SetParametersAtomicallyResponse { result: result(r) };
                sent("set_parameters_atomically", self.set_atomically.send_response(id, response));
            },
        );
        serve_requests(
            "list_parameters",
            || self.list.receive_request(),
            |(id, req)| {
                let result = list(node.list_parameters(), &req);
                sent("list_parameters", self.list.send_response(id, ListParametersResponse { result }));
            },
        );
        serve_requests(
            "describe_parameters",
            || self.describe.receive_request(),
            |(id, req)| {
                let values = req.names.iter().map(|n| descriptor(n, node.get_parameter(n).as_ref())).collect();
                sent("describe_parameters", self.describe.send_response(id, DescribeParametersResponse { values }));
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptors_come_from_the_parameter_table() {
        let d = descriptor("threshold", Some(&ParameterValue::Double(0.5)));
        assert_eq!((d.r#type, d.read_only), (3, false));
        assert!(d.description.contains("threshold"), "{d:?}");
        assert_eq!((d.floating_point_range[0].from_value, d.floating_point_range[0].to_value), (-1.0, 1.0));
        let d = descriptor("threads", Some(&ParameterValue::Integer(2)));
        assert!(d.read_only && d.integer_range[0].from_value == 1, "{d:?}");
        assert_eq!(descriptor("no_such", None).r#type, 0);
    }

    #[test]
    fn list_follows_prefixes_and_depth() {
        let names = vec!["a".to_string(), "b.c".into(), "b.d.e".into()];
        let req = |prefixes: Vec<&str>, depth| ListParametersRequest {
            prefixes: prefixes.into_iter().map(String::from).collect(),
            depth,
        };
        assert_eq!(list(names.clone(), &req(vec![], 0)).names.len(), 3);
        assert_eq!(list(names.clone(), &req(vec![], 1)).names, vec!["a".to_string()]);
        let r = list(names, &req(vec!["b"], 0));
        assert_eq!(r.names, vec!["b.c".to_string(), "b.d.e".into()]);
        assert_eq!(r.prefixes, vec!["b".to_string(), "b.d".into()]);
    }
}
