//! The DDS helpers every ROS-facing file of the node shares: the participant and its node
//! ([`start_node`]), QoS from the parameters, typed publishers, subscriptions and service
//! servers, and graph queries. Below [`crate::ros`] (the pipeline's threads),
//! [`crate::managed`] and [`crate::param_services`]; [`crate::node`] runs them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context as _, Result};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::parameters::ParameterValue;
use ros2_client::qos::{History, Reliability, WhenFull};
use ros2_client::service::Server;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, ServiceMapping,
    ServiceTypeName, Subscription,
};
use smoke_seg_msgs::diagnostic_msgs::DiagnosticArray;
use smoke_seg_msgs::rosgraph_msgs::Clock;
use smoke_seg_msgs::RosMessage;

use crate::security::Security;
use smoke_seg_core::params::{InputQos, NodeConfig};

/// How long a loop waits on DDS before it looks at its stop flag again.
pub(crate) const POLL: Duration = Duration::from_millis(100);

/// The most samples one [`drain`] takes, so that a reader that keeps failing cannot hold its loop.
const DRAIN_MAX: usize = 10_000;

/// Takes everything a subscription or service holds now, in order, to `each`: a sample or
/// request, or the error of one that could not be read (its CDR), after which the next one is
/// taken (a bad sample is consumed by the read that refuses it). Every take loop of the node
/// and the fuse node goes through here.
pub(crate) fn drain<T, E>(mut take: impl FnMut() -> Result<Option<T>, E>, mut each: impl FnMut(Result<T, E>)) {
    for _ in 0..DRAIN_MAX {
        match take() {
            Ok(Some(t)) => each(Ok(t)),
            Ok(None) => break,
            Err(e) => each(Err(e)),
        }
    }
}

/// Requests that could not be read, since start-up, over every service of the process.
static BAD_REQUESTS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// At most one warning per service every 10 s about its unreadable requests.
static BAD_REQUEST_LOG: std::sync::LazyLock<smoke_seg_core::pipeline::RateLimiter> =
    std::sync::LazyLock::new(|| smoke_seg_core::pipeline::RateLimiter::new(Duration::from_secs(10)));

/// [`drain`] of a service's requests: each to `answer`; an unreadable one is counted and logged
/// (rate-limited) naming `service`.
pub(crate) fn serve_requests<T, E: std::fmt::Debug>(
    service: &str,
    take: impl FnMut() -> Result<Option<T>, E>,
    mut answer: impl FnMut(T),
) {
    drain(take, |request| match request {
        Ok(r) => answer(r),
        Err(e) => {
            let total = BAD_REQUESTS.fetch_add(1, Ordering::Relaxed) + 1;
            if BAD_REQUEST_LOG.allow(service) {
                tracing::warn!(service, total, "dropped a request that could not be read: {e:?}");
            }
        }
    });
}

/// Logs a response that could not be sent (rate-limited with the unreadable requests).
pub(crate) fn sent<E: std::fmt::Debug>(service: &str, result: Result<(), E>) {
    if let Err(e) = result {
        if BAD_REQUEST_LOG.allow(service) {
            tracing::warn!(service, "a response could not be sent: {e:?}");
        }
    }
}

/// `ROS_DOMAIN_ID`: 0 when unset or empty, as rcl; a value that is not a domain (0..=232) is
/// refused, naming the variable (rcl refuses it too; domain 0 would put the node on another graph).
pub fn domain_id(value: Option<&str>) -> Result<u16> {
    match value.map(str::trim).filter(|v| !v.is_empty()) {
        None => Ok(0),
        Some(v) => v
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .with_context(|| format!("ROS_DOMAIN_ID={v:?} is not a domain id (0 to 232): set a number or unset it")),
    }
}

pub(crate) fn type_name<M: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

pub(crate) fn output_qos(cfg: &NodeConfig) -> QosProfile {
    let q = QosProfile::publisher_default().history(History::KeepLast { depth: cfg.startup.output_depth });
    match cfg.startup.output_qos {
        InputQos::SensorData => q.reliability(Reliability::BestEffort),
        InputQos::Reliable => q.reliability_reliable(WhenFull::Wait(Duration::from_millis(20))),
    }
}

pub(crate) fn input_qos(cfg: &NodeConfig) -> QosProfile {
    let q = QosProfile::subscription_default().history(History::KeepLast { depth: cfg.startup.input_depth });
    match cfg.startup.input_qos {
        InputQos::SensorData => q.reliability(Reliability::BestEffort),
        InputQos::Reliable => q.reliability_reliable(WhenFull::DEFAULT),
    }
}

/// The `/diagnostics` publisher (remappable): reliable, keep last `output_depth`, whatever
/// `output_qos` says, so a reliable aggregator (diagnostic_aggregator, rqt_robot_monitor)
/// matches it.
pub(crate) fn diagnostics_publisher(node: &mut Node, cfg: &NodeConfig) -> Result<Publisher<DiagnosticArray>> {
    let qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(20)))
        .history(History::KeepLast { depth: cfg.startup.output_depth });
    publisher(node, cfg, "/diagnostics", &qos)
}

/// A publisher of the node's topic `name` (resolved and remapped by `cfg`).
pub(crate) fn publisher<M: RosMessage>(
    node: &mut Node,
    cfg: &NodeConfig,
    name: &str,
    qos: &QosProfile,
) -> Result<Publisher<M>> {
    publisher_resolved(node, &cfg.topic(name), qos)
}

/// The DDS topic of the fully resolved name `resolved`, typed `M`.
fn topic_of<M: RosMessage>(
    node: &mut Node,
    resolved: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic> {
    let name = Name::parse(resolved).map_err(|e| anyhow::anyhow!("topic {resolved}: {e:?}"))?;
    node.create_topic(&name, type_name::<M>(), qos).with_context(|| format!("creating topic {resolved}"))
}

/// A publisher of the fully resolved topic `resolved`.
pub(crate) fn publisher_resolved<M: RosMessage>(
    node: &mut Node,
    resolved: &str,
    qos: &QosProfile,
) -> Result<Publisher<M>> {
    let topic = topic_of::<M>(node, resolved, qos)?;
    node.create_publisher::<M>(&topic, None).with_context(|| format!("publishing {resolved}"))
}

pub(crate) fn subscription<M: RosMessage + 'static>(
    node: &mut Node,
    resolved: &str,
    qos: &QosProfile,
) -> Result<Subscription<M>> {
    let topic = topic_of::<M>(node, resolved, qos)?;
    node.create_subscription::<M>(&topic, None).with_context(|| format!("subscribing to {resolved}"))
}

/// A server of the node's service `~/name` of type `package/srv/ty` (reliable, keep last 10).
pub(crate) fn service<Q, R>(
    node: &mut Node,
    cfg: &NodeConfig,
    name: &str,
    package: &str,
    ty: &str,
) -> Result<Server<Q, R>>
where
    Q: ros2_client::Message + Clone + 'static,
    R: ros2_client::Message + 'static,
{
    let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
    let fq = cfg.fully_qualified_name();
    let service = Name::new(&fq, name).map_err(|e| anyhow::anyhow!("service {fq}/{name}: {e:?}"))?;
    node.create_server(ServiceMapping::Enhanced, &service, &ServiceTypeName::new(package, ty), qos.clone(), qos)
        .with_context(|| format!("creating the service {fq}/{name}"))
}

/// Readers of a ROS topic on the graph (ros2-client's per-publisher count logs an ERROR for a
/// publisher that no reader has matched yet).
pub(crate) fn readers_of(context: &Context, topic: &str) -> usize {
    let dds_name = format!("rt{topic}");
    context
        .domain_participant()
        .discovered_readers()
        .iter()
        .filter(|r| r.subscription_topic_data.topic_name == dds_name)
        .count()
}

/// A DDS participant with one ROS node and the thread of its spinner (discovery, rosout and
/// `/parameter_events`), which runs until the node is dropped. The parameter services are
/// served by the node's main or managed loop ([`crate::param_services`]), not by the spinner.
pub struct RosNode {
    pub context: Context,
    pub node: Node,
    /// Whether DDS-Security is on for this participant.
    pub secured: bool,
    spin: JoinHandle<()>,
}

impl RosNode {
    /// Ends the node cleanly: the node (which stops its spinner), the spinner's thread (which
    /// drops its services while the participant lives), then the participant. Any other order
    /// logs an ERROR per entity from RustDDS. A [`ClockReader`] is stopped before.
    pub fn close(self) {
        drop(self.node);
        let _ = self.spin.join();
        drop(self.context);
    }
}

/// The `/clock` reader (`rosgraph_msgs/msg/Clock`, best effort, keep last 1: it matches reliable
/// and best-effort publishers) on a thread of its own, which keeps [`smoke_seg_core::clock`] current.
/// Made only once `use_sim_time` is on ([`follow_clock`]): a node on the system clock has no
/// `/clock` entity at all.
pub struct ClockReader {
    thread: JoinHandle<()>,
    stop: Arc<AtomicBool>,
}

impl ClockReader {
    fn start(node: &mut Node) -> Result<Self> {
        let qos = QosProfile::subscription_default()
            .reliability(Reliability::BestEffort)
            .history(History::KeepLast { depth: 1 });
        let sub = subscription::<Clock>(node, "/clock", &qos)?;
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::Builder::new().name("clock".into()).spawn(move || clock_loop(sub, &s))?;
        Ok(ClockReader { thread, stop })
    }

    /// Stops and joins the reader's thread (before the node closes).
    pub fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.join();
    }
}

/// [`smoke_seg_core::clock`] follows the node's `use_sim_time` parameter, and `reader` is made the
/// first time it is on (at start-up or by `ros2 param set`). Call after each parameter request.
pub fn follow_clock(node: &mut Node, reader: &mut Option<ClockReader>) {
    sync_use_sim_time(node);
    if smoke_seg_core::clock::is_sim_time() && reader.is_none() {
        match ClockReader::start(node) {
            Ok(r) => *reader = Some(r),
            Err(e) => {
                tracing::error!("use_sim_time: cannot subscribe to /clock ({e:#}); stamps stay at the last /clock time")
            }
        }
    }
}

/// [`smoke_seg_core::clock`] follows the node's `use_sim_time` parameter (ros2-client's store holds it).
pub(crate) fn sync_use_sim_time(node: &Node) {
    smoke_seg_core::clock::use_sim_time(node.get_parameter("use_sim_time") == Some(ParameterValue::Boolean(true)));
}

/// Takes `/clock` messages into [`smoke_seg_core::clock`] until `stop`; an undecodable one is logged
/// once and skipped.
fn clock_loop(mut sub: Subscription<Clock>, stop: &AtomicBool) {
    let mut poll = match Poll::new() {
        Ok(p) => p,
        Err(e) => {
            tracing::error!("cannot create a poller for /clock: {e}");
            return;
        }
    };
    if let Err(e) = poll.registry().register(&mut sub, Token(0), Interest::READABLE) {
        tracing::error!("cannot poll /clock: {e}");
        return;
    }
    let (mut events, mut refused) = (Events::with_capacity(4), 0u64);
    while !stop.load(Ordering::Relaxed) {
        if poll.poll(&mut events, Some(POLL)).is_err() {
            continue;
        }
        drain(
            || sub.take(),
            |m| match m {
                Ok((m, _)) => smoke_seg_core::clock::tick(m.clock),
                Err(e) => {
                    refused += 1;
                    if refused == 1 {
                        tracing::warn!("an undecodable /clock message was skipped (logged once): {e:?}");
                    }
                }
            },
        );
    }
}

/// A DDS participant on `ROS_DOMAIN_ID` (default 0) with one ROS node and its spinner, secured
/// as the `ROS_SECURITY_*` variables say ([`crate::security`]).
pub fn start_node(namespace: &str, name: &str, options: NodeOptions) -> Result<RosNode> {
    let domain = domain_id(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
    let security = crate::security::from_env(&smoke_seg_core::params::fully_qualified(namespace, name))?;
    match &security {
        Security::Off { warning: Some(w) } => tracing::warn!("{w}"),
        Security::Enclave { enclave, dir } => tracing::info!("DDS-Security: enclave {enclave} ({})", dir.display()),
        Security::Off { warning: None } => {}
    }
    let options_dds = crate::security::apply(ContextOptions::new().domain_id(domain), &security);
    let context = Context::with_options(options_dds).context("starting DDS")?;
    let mut node = context
        .new_node(
            NodeName::new(namespace, name).map_err(|e| anyhow::anyhow!("node name {namespace}/{name}: {e:?}"))?,
            options,
        )
        .context("creating the node")?;
    let spinner = node.spinner().context("node spinner")?;
    let spin = std::thread::Builder::new().name("ros-spin".into()).spawn(move || {
        if let Err(e) = futures::executor::block_on(spinner.spin()) {
            tracing::error!("the node's spinner stopped (discovery, /rosout and /parameter_events with it): {e:?}");
        }
    })?;
    let secured = matches!(security, Security::Enclave { .. });
    Ok(RosNode { context, node, secured, spin })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_domain_id_is_a_domain_or_refused_by_name() {
        assert_eq!(domain_id(None).expect("unset"), 0);
        assert_eq!(domain_id(Some("")).expect("empty"), 0);
        assert_eq!(domain_id(Some(" 42 ")).expect("42"), 42);
        for bad in ["abc", "-1", "233", "70000"] {
            let e = domain_id(Some(bad)).expect_err(bad).to_string();
            assert!(e.contains("ROS_DOMAIN_ID") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn drain_goes_past_a_bad_sample_in_order_and_stops_when_empty() {
        let mut queue = vec![Ok(Some(3)), Err("bad cdr"), Ok(Some(1)), Ok(None), Ok(Some(9))].into_iter();
        let mut got = Vec::new();
        drain(|| queue.next().unwrap_or(Ok(None)), |v| got.push(v));
        assert_eq!(got, vec![Ok(3), Err("bad cdr"), Ok(1)]);
    }
}
