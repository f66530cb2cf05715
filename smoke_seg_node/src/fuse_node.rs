//! `smoke_seg_fuse`: the fleet's fires on one map. Subscribes to the `~/bearings` of several
//! namespaced smoke_seg nodes (`bearing_topics`) over DDS, fuses them ([`smoke_seg_core::fuse::Fuser`])
//! and publishes `/fire_locations` (smoke_seg_msgs/SmokeLocationArray) every `publish_period`
//! seconds while bearings arrive. DDS carries everything between vehicles.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::{History, WhenFull};
use ros2_client::{NodeOptions, QosProfile, Subscription};
use serde_yaml_ng::Value;
use smoke_seg_msgs::smoke_seg_msgs::{SmokeBearing, SmokeBearingArray, SmokeLocationArray};

use crate::dds::{start_node, subscription, POLL};
use smoke_seg_core::fuse::{FuseConfig, Fuser};
use smoke_seg_core::params::resolve_topic;
use smoke_seg_core::ros_args::RosArgs;

/// The fuse node's parameters: `(name, default, documentation)`.
pub const FUSE_PARAMETERS: &[(&str, &str, &str)] = &[
    ("bearing_topics", "['/uav1/smoke_seg_node/bearings']", "smoke_seg_msgs/SmokeBearingArray topics of the vehicles"),
    ("ground_altitude", "0.0", "the terrain's altitude (WGS84 ellipsoid), metres"),
    ("ground_sigma", "20.0", "its standard deviation, metres"),
    ("window", "600.0", "seconds of bearings (by stamps, behind the newest) fused"),
    ("gate", "500.0", "tracks located closer than this (metres) are one fire"),
    ("publish_period", "1.0", "seconds between /fire_locations messages"),
    ("use_sim_time", "false", "ROS 2's built-in parameter: /rosout stamped from /clock (rosgraph_msgs/Clock); the fused fires keep their bearings' stamps"),
    ("map_path", "''", "a map picture (PNG) of the vehicles' tracks, bearings and the fires, rewritten with each fire_locations, and the same as GeoJSON beside it (map.geojson); '' = none"),
];

/// Bearings kept per source for the map (the newest).
const MAP_BEARINGS: usize = 5000;

/// The validated configuration of the fuse node.
#[derive(Debug, Clone, PartialEq)]
pub struct FuseNodeConfig {
    pub node_name: String,
    pub namespace: String,
    pub bearing_topics: Vec<String>,
    pub fuse: FuseConfig,
    pub publish_period: f64,
    pub map_path: Option<std::path::PathBuf>,
    /// The fused fires' topic: `fire_locations` under the node's namespace, remapped by `-r`.
    pub output_topic: String,
    pub use_sim_time: bool,
}

fn number(name: &str, v: &Value, min: f64, max: f64) -> Result<f64> {
    let f = v.as_f64().with_context(|| format!("parameter '{name}' must be a number, got {v:?}"))?;
    if !f.is_finite() || f < min || f > max {
        bail!("parameter '{name}' = {f} is out of range: {min}..={max}");
    }
    Ok(f)
}

impl FuseNodeConfig {
    /// From the command line's `-p name:=value` (unknown names and bad values are errors).
    pub fn from_args(args: &RosArgs) -> Result<Self> {
        let mut values: std::collections::BTreeMap<&str, Value> = FUSE_PARAMETERS
            .iter()
            .map(|(n, d, _)| Ok((*n, serde_yaml_ng::from_str(d)?)))
            .collect::<Result<_, serde_yaml_ng::Error>>()?;
        for (name, raw) in &args.params {
            let Some((known, _, _)) = FUSE_PARAMETERS.iter().find(|(n, _, _)| n == name) else {
                let names: Vec<&str> = FUSE_PARAMETERS.iter().map(|(n, _, _)| *n).collect();
                bail!("unknown parameter '{name}'; known parameters: {}", names.join(", "));
            };
            let v: Value = serde_yaml_ng::from_str(raw).with_context(|| format!("parameter '{name}': {raw:?}"))?;
            values.insert(known, v);
        }
        if !args.params_files.is_empty() {
            bail!("smoke_seg_fuse takes -p name:=value only (no --params-file yet)");
        }
        let node_name = args.node_name.clone().unwrap_or_else(|| "smoke_seg_fuse".into());
        let namespace = format!("/{}", args.namespace.as_deref().unwrap_or_default().trim_matches('/'));
        let topics: Vec<String> = values["bearing_topics"]
            .as_sequence()
            .context("parameter 'bearing_topics' must be a list of topics")?
            .iter()
            .map(|t| t.as_str().map(|t| resolve_topic(t, &namespace, &node_name)))
            .collect::<Option<_>>()
            .context("parameter 'bearing_topics' must be a list of strings")?;
        if topics.is_empty() {
            bail!("parameter 'bearing_topics' is empty: name the vehicles' ~/bearings topics");
        }
        let fuse = FuseConfig {
            ground_altitude: number("ground_altitude", &values["ground_altitude"], -1000.0, 9000.0)?,
            ground_sigma: number("ground_sigma", &values["ground_sigma"], 0.01, 10000.0)?,
            window_s: number("window", &values["window"], 1.0, 86400.0)?,
            gate_m: number("gate", &values["gate"], 1.0, 1e5)?,
            ..FuseConfig::default()
        };
        let publish_period = number("publish_period", &values["publish_period"], 0.05, 3600.0)?;
        let map_path = values["map_path"].as_str().context("parameter 'map_path' must be a string")?.to_string();
        let map_path = (!map_path.is_empty()).then(|| std::path::PathBuf::from(map_path));
        let resolve = |t: &str| resolve_topic(t, &namespace, &node_name);
        let output = resolve("fire_locations");
        let output_topic =
            args.remaps.iter().find(|(from, _)| resolve(from) == output).map_or(output.clone(), |(_, to)| resolve(to));
        let use_sim_time =
            values["use_sim_time"].as_bool().context("parameter 'use_sim_time' must be a bool (true or false)")?;
        Ok(FuseNodeConfig {
            node_name,
            namespace,
            bearing_topics: topics,
            fuse,
            publish_period,
            map_path,
            output_topic,
            use_sim_time,
        })
    }
}

/// The map picture; the reason it could not be written, logged once until it is written again.
fn write_map(
    path: &std::path::Path,
    topics: &[String],
    bearings: &[std::collections::VecDeque<SmokeBearing>],
    fires: &[smoke_seg_msgs::smoke_seg_msgs::SmokeLocation],
    failing: &mut bool,
) {
    let input = smoke_seg_core::map::MapInput {
        title: "smoke_seg_fuse: bearings and fires",
        sources: topics.iter().cloned().zip(bearings.iter().map(|b| b.iter().cloned().collect())).collect(),
        fires: fires.to_vec(),
    };
    match smoke_seg_core::map::write_map(path, &input) {
        Err(e) if !*failing => {
            tracing::warn!("cannot write the map {} (fix the path or -p map_path:=''): {e}", path.display());
            *failing = true;
        }
        Err(_) => {}
        Ok(_) => *failing = false,
    }
}

/// Runs the fuse node until `stop`.
pub fn run(cfg: &FuseNodeConfig, stop: &AtomicBool) -> Result<()> {
    let options = NodeOptions::new()
        .enable_rosout(true)
        .declare_parameter("use_sim_time", ros2_client::parameters::ParameterValue::Boolean(cfg.use_sim_time));
    let mut ros = start_node(&cfg.namespace, &cfg.node_name, options)?;
    let mut clock = None;
    crate::dds::follow_clock(&mut ros.node, &mut clock);
    let qos = QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 50 });
    let mut subs: Vec<Subscription<SmokeBearingArray>> = Vec::new();
    for t in &cfg.bearing_topics {
        subs.push(subscription(&mut ros.node, t, &qos)?);
        tracing::info!(topic = %t, "bearings input");
    }
    let out = crate::dds::publisher_resolved::<SmokeLocationArray>(&mut ros.node, &cfg.output_topic, &qos)?;
    let mut poll = Poll::new().context("creating a poller")?;
    for (i, s) in subs.iter_mut().enumerate() {
        poll.registry().register(s, Token(i), Interest::READABLE).context("polling a bearings topic")?;
    }
    let mut fuser = Fuser::default();
    let mut for_map: Vec<std::collections::VecDeque<SmokeBearing>> = vec![Default::default(); subs.len()];
    let mut events = Events::with_capacity(8);
    let period = Duration::from_secs_f64(cfg.publish_period);
    let (mut next, mut fresh, mut refused, mut map_failing) = (Instant::now() + period, false, 0usize, false);
    let (warn, mut unreadable) = (smoke_seg_core::pipeline::RateLimiter::new(Duration::from_secs(10)), 0u64);
    while !stop.load(Ordering::Relaxed) {
        let _ = poll.poll(&mut events, Some(POLL.min(period)));
        for (i, (s, topic)) in subs.iter().zip(&cfg.bearing_topics).enumerate() {
            crate::dds::drain(
                || s.take(),
                |taken| match taken {
                    Ok((m, _)) => {
                        refused += fuser.add(i, &m, &cfg.fuse);
                        fresh = true;
                        if cfg.map_path.is_some() {
                            for_map[i].extend(m.bearings.into_iter().filter(|b| b.confirmed));
                            while for_map[i].len() > MAP_BEARINGS {
                                for_map[i].pop_front();
                            }
                        }
                    }
                    Err(e) => {
                        unreadable += 1;
                        if warn.allow(topic) {
                            tracing::warn!(
                                topic,
                                total = unreadable,
                                "dropped a bearing array that could not be read: {e:?}"
                            );
                        }
                    }
                },
            );
        }
        if Instant::now() >= next {
            next += period;
            if fresh {
                let fires = fuser.fires(&cfg.fuse);
                tracing::debug!(fires = fires.locations.len(), refused, "fused");
                if let Some(path) = &cfg.map_path {
                    write_map(path, &cfg.bearing_topics, &for_map, &fires.locations, &mut map_failing);
                }
                if let Err(e) = out.publish(fires) {
                    if warn.allow("fire_locations") {
                        tracing::warn!("the fused fires could not be published: {e:?}");
                    }
                }
                fresh = false;
            }
        }
    }
    drop(subs);
    drop(out);
    if let Some(c) = clock {
        c.stop();
    }
    ros.close();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(cmdline: &str) -> Result<FuseNodeConfig> {
        let args = smoke_seg_core::ros_args::parse(cmdline.split_whitespace().map(String::from))?;
        FuseNodeConfig::from_args(&args)
    }

    #[test]
    fn the_output_is_relative_and_remappable_and_use_sim_time_is_taken() -> Result<()> {
        let c = config("--ros-args -r __ns:=/fleet -p bearing_topics:=[/uav1/smoke_seg_node/bearings]")?;
        assert_eq!((c.output_topic.as_str(), c.use_sim_time), ("/fleet/fire_locations", false));
        let c = config("--ros-args -r fire_locations:=/fires -p use_sim_time:=true")?;
        assert_eq!((c.output_topic.as_str(), c.use_sim_time), ("/fires", true));
        let e = config("--ros-args -p use_sim_time:=1").err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("'use_sim_time'"), "{e}");
        Ok(())
    }
}
