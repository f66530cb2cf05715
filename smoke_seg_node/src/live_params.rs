//! The node's parameters on the ROS graph (`ros2 param list`, `get`, `set`): every parameter
//! declared with its start-up value; the [`smoke_seg_core::params::RUNTIME_PARAMETERS`] settable while the node runs,
//! checked by the same table as the command line and taking effect from the next frame; the
//! others refused as read-only. Changes go out on `/parameter_events` (ros2-client's store).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use ros2_client::parameters::{raw, ParameterValue};
use ros2_client::{Node, NodeOptions};
use serde_yaml_ng::Value;

use smoke_seg_core::params::{NodeConfig, Tunables};
use smoke_seg_core::sync::LockRecovered;

/// The run-time settings, shared between the parameter services and the output thread.
pub struct LiveParams {
    tunables: Mutex<Tunables>,
    /// Bumped on every accepted change.
    generation: AtomicU64,
    /// Before the node is up, the store's first check of each declared value passes as is.
    started: AtomicBool,
}

/// An f32 as the f64 it prints as (0.6, not 0.6000000238418579).
pub fn short_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x.into())
}

/// A YAML value of the parameter table as a ROS parameter value.
fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap_or_default()),
        Value::Number(n) => ParameterValue::Double(n.as_f64().unwrap_or_default()),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Sequence(items) => {
            ParameterValue::StringArray(items.iter().filter_map(|i| i.as_str().map(String::from)).collect())
        }
        _ => ParameterValue::NotSet,
    }
}

/// A ROS parameter value as YAML, for the table's checks.
fn from_ros(v: &ParameterValue) -> Value {
    match v {
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::from(*i),
        ParameterValue::Double(f) => Value::from(*f),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::StringArray(a) => Value::Sequence(a.iter().map(|s| Value::String(s.clone())).collect()),
        _ => Value::Null,
    }
}

impl LiveParams {
    /// Starts from the start-up values (an unset `threshold` stays unset: the model's).
    pub fn new(tunables: Tunables) -> Arc<Self> {
        Arc::new(LiveParams {
            tunables: Mutex::new(tunables),
            generation: AtomicU64::new(0),
            started: AtomicBool::new(false),
        })
    }

    /// The settings now.
    pub fn current(&self) -> Tunables {
        self.tunables.locked().clone()
    }

    /// From now on, sets are checked (call once the node is created).
    pub fn mark_started(&self) {
        self.started.store(true, Ordering::SeqCst);
    }

    /// The settings, when they changed since generation `seen` (which is updated).
    pub fn changed_since(&self, seen: &mut u64) -> Option<Tunables> {
        let now = self.generation.load(Ordering::SeqCst);
        if now == *seen {
            return None;
        }
        *seen = now;
        self.tunables.lock().ok().map(|t| t.clone())
    }

    /// Checks a set without applying it.
    fn check(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        let mut t = self.tunables.lock().map_err(|_| "parameter state poisoned".to_string())?.clone();
        t.set(name, &from_ros(value)).map_err(|e| e.to_string())
    }

    /// Applies a set once it passes the table's checks (as `ros2 param set` does through the
    /// node's callback), or says why not.
    pub fn apply(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        let mut t = self.tunables.lock().map_err(|_| "parameter state poisoned".to_string())?;
        let before = t.clone();
        t.set(name, &from_ros(value)).map_err(|e| e.to_string())?;
        if *t != before {
            self.generation.fetch_add(1, Ordering::SeqCst);
            let text = serde_yaml_ng::to_string(&from_ros(value)).unwrap_or_default();
            tracing::info!(parameter = name, value = %text.trim(), "parameter set");
        }
        Ok(())
    }

    /// `set_parameters_atomically`: every value checked (declared, same type, valid together)
    /// before any is set.
    pub fn set_all_or_none(&self, node: &Node, params: Vec<raw::Parameter>) -> Result<(), String> {
        let mut trial = self.current();
        let params: Vec<(String, ParameterValue)> = params.into_iter().map(|p| (p.name, p.value.into())).collect();
        for (name, value) in &params {
            let Some(old) = node.get_parameter(name) else {
                return Err(format!("Setting undeclared parameter '{name}' is not allowed."));
            };
            if std::mem::discriminant(&old) != std::mem::discriminant(value) {
                return Err(format!("Cannot change the type of parameter '{name}'."));
            }
            if !smoke_seg_core::params::is_builtin(name) {
                trial.set(name, &from_ros(value)).map_err(|e| e.to_string())?;
            }
        }
        params.into_iter().try_for_each(|(name, value)| node.set_parameter(&name, value))
    }

    /// Node options that declare every parameter with its value in `cfg` and route sets
    /// through these checks.
    pub fn node_options(self: &Arc<Self>, cfg: &NodeConfig) -> NodeOptions {
        // The parameter services are [`crate::param_services`]'s (descriptions and ranges).
        let mut options =
            NodeOptions::new().enable_rosout(true).allow_undeclared_parameters(false).start_parameter_services(false);
        for (name, value) in &cfg.values {
            options = options.declare_parameter(name, to_ros(value));
        }
        let (c, a) = (self.clone(), self.clone());
        options
            .parameter_validator(Box::new(move |name, value| c.check(name, value)))
            .parameter_set_action(Box::new(move |name, value| a.apply(name, value)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_cross_to_ros_and_back() {
        for v in [Value::Bool(true), Value::from(3), Value::from(0.25), Value::String("x".into())] {
            assert_eq!(from_ros(&to_ros(&v)), v);
        }
        let list = Value::Sequence(vec![Value::String("/a".into())]);
        assert_eq!(to_ros(&list), ParameterValue::StringArray(vec!["/a".into()]));
    }

    #[test]
    fn sets_are_checked_after_start_and_bump_the_generation() {
        let cfg = NodeConfig::from_args(&Default::default()).expect("defaults");
        let live = LiveParams::new(cfg.tunables.clone());
        assert_eq!(live.current().threshold, None, "no threshold given: the model's");
        assert!(live.check("threads", &ParameterValue::Integer(9)).is_ok(), "start-up values pass as declared");
        live.mark_started();
        let mut seen = 0;
        assert!(live.changed_since(&mut seen).is_none());
        live.apply("threshold", &ParameterValue::Double(0.4)).expect("threshold");
        assert_eq!(live.changed_since(&mut seen).map(|t| t.threshold), Some(Some(0.4)));
        live.apply("threshold", &ParameterValue::Double(-1.0)).expect("the model's again");
        assert_eq!(live.changed_since(&mut seen).map(|t| t.threshold), Some(None));
        assert!(live.check("threads", &ParameterValue::Integer(9)).expect_err("ro").contains("read-only"));
        assert!(live.check("threshold", &ParameterValue::Double(7.0)).is_err());
        live.apply("confirm_k", &ParameterValue::Integer(2)).expect("confirm_k");
        assert_eq!(live.changed_since(&mut seen).map(|t| t.confirm_k), Some(2));
        assert!(live.changed_since(&mut seen).is_none());
    }
}
