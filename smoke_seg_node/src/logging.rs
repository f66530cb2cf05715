//! Log levels as ROS 2 sets them: the node's own messages at INFO and its dependencies (RustDDS,
//! ros2-client, ONNX Runtime) at WARN by default; `--log-level LEVEL` sets the node's level and
//! `--log-level NAME:=LEVEL` one logger's, where NAME is the node's name (or `smoke_seg`) or a
//! dependency's target (`rustdds`, `ros2_client`, `ort`). `RUST_LOG`, when set, replaces all of it.
//! RustDDS's note on every large UDP datagram is dropped at any level. Once the node exists, its
//! own records also go to `/rosout` ([`publish_to_rosout`]).

use std::cell::Cell;
use std::sync::OnceLock;

use ros2_client::builtin_interfaces::Time;
use ros2_client::log::{Log, LogLevel};
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw as _};
use ros2_client::ROSTime;
use smoke_seg_core::sync::LockRecovered;

/// The crates whose messages are the node's own.
const OWN_TARGETS: &[&str] = &["smoke_seg_node", "smoke_seg_infer", "smoke_seg_msgs", "smoke_seg"];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LogLevelError {
    #[error("unknown log level {0:?} (one of debug, info, warn, error, fatal, unset)")]
    Level(String),
    #[error("--log-level {0:?}: the logger name is empty")]
    EmptyName(String),
}

/// A ROS severity name (any case) as a `tracing` level directive.
fn level(ros: &str) -> Result<&'static str, LogLevelError> {
    match ros.to_ascii_lowercase().as_str() {
        "debug" => Ok("debug"),
        "info" | "unset" => Ok("info"),
        "warn" | "warning" => Ok("warn"),
        "error" | "fatal" => Ok("error"),
        _ => Err(LogLevelError::Level(ros.to_string())),
    }
}

/// The more severe (quieter) of two directives.
fn quieter(a: &'static str, b: &'static str) -> &'static str {
    let rank = |l: &str| ["debug", "info", "warn", "error"].iter().position(|x| *x == l).unwrap_or(1);
    if rank(a) >= rank(b) {
        a
    } else {
        b
    }
}

/// The `EnvFilter` directives for the node's `--log-level` arguments, in order (a later one
/// overrides an earlier one for the same logger). `node_name` is this node's name.
pub fn filter_directives(levels: &[String], node_name: &str) -> Result<String, LogLevelError> {
    let mut own = "info";
    let mut deps = "warn";
    let mut named: Vec<(String, &'static str)> = Vec::new();
    for arg in levels {
        match arg.split_once(":=") {
            None => {
                own = level(arg)?;
                deps = quieter("warn", own);
            }
            Some(("", _)) => return Err(LogLevelError::EmptyName(arg.clone())),
            Some((name, l)) if name == node_name || OWN_TARGETS.contains(&name) => own = level(l)?,
            Some((name, l)) => named.push((name.replace('.', "::"), level(l)?)),
        }
    }
    let mut d = vec![deps.to_string()];
    d.extend(OWN_TARGETS.iter().map(|t| format!("{t}={own}")));
    d.extend(named.into_iter().map(|(n, l)| format!("{n}={l}")));
    Ok(d.join(","))
}

/// RustDDS records that are not news for an operator. Two kinds come once per packet, so they
/// would flood the log:
/// - the WARN on every UDP datagram over 1500 bytes, which is each fragment of every image it
///   sends or relays: a note, not a problem; dropped (the sender's other warnings still show);
/// - with DDS-Security, the ERROR on every unprotected packet from a participant without
///   credentials ("Received an unprotected message ..."): a refusal an operator should see, but
///   an intruder could fill the disk with it; shown at most once per [`REFUSAL_EVERY`].
///
/// And two kinds come at start-up: with DDS-Security on, notes about the participant's own
/// endpoints matching each other ([`about_itself`]); and the ERROR that `/clock` has two types
/// in the participant ([`own_clock_conflict`]); both dropped.
struct PerPacketNoise;

/// Whether a record is RustDDS's "Inconsistent topic update" for `/clock` between
/// `rosgraph_msgs/Clock` (the node's reader, [`crate::dds`]) and `builtin_interfaces/Time`
/// (ros2-client's spinner's own reader, which no real `/clock` publisher matches): the one
/// conflict of two readers in this participant, once at start-up; nothing is wrong on the graph.
fn own_clock_conflict(message: &str) -> bool {
    message.starts_with("Inconsistent topic update")
        && message.contains("\"rosgraph_msgs::msg::dds_::Clock_\"")
        && message.contains("\"builtin_interfaces::msg::dds_::Time_\"")
}

/// Whether a record is about a participant's endpoints matching each other (every GUID it
/// names has the same prefix): with DDS-Security on, RustDDS warns that its own built-in
/// endpoints "have incompatible security" and errs that it has no crypto handle for its own
/// reader-writer pairs, once per pair at start-up. Nothing is wrong with the remote peers then.
fn about_itself(message: &str) -> bool {
    let mut prefixes = message.match_indices("GUID {").filter_map(|(i, m)| message.get(i + m.len()..i + m.len() + 24));
    let Some(first) = prefixes.next() else { return false };
    let mut n = 1;
    for p in prefixes {
        if p != first {
            return false;
        }
        n += 1;
    }
    n >= 2 && first.bytes().all(|b| b.is_ascii_hexdigit())
}

/// How often a secured participant's refusals of unprotected packets are logged at most.
const REFUSAL_EVERY: std::time::Duration = std::time::Duration::from_secs(10);

/// When a refusal was last let through.
static LAST_REFUSAL: std::sync::Mutex<Option<std::time::Instant>> = std::sync::Mutex::new(None);

/// Whether a refusal of an unprotected packet may be logged now (and if so, from now on not for
/// [`REFUSAL_EVERY`]).
fn refusal_due() -> bool {
    let mut last = LAST_REFUSAL.locked();
    let now = std::time::Instant::now();
    let due = last.is_none_or(|t| now.duration_since(t) >= REFUSAL_EVERY);
    if due {
        *last = Some(now);
    }
    due
}

/// An event's `message`, its `log.target` when it came from the `log` crate (as RustDDS's do:
/// their metadata's own target is then `log`), and its other fields as `key=value`.
#[derive(Default)]
struct RecordText {
    message: String,
    log_target: String,
    fields: Vec<String>,
}

impl RecordText {
    fn put(&mut self, name: &str, value: String) {
        match name {
            "message" => self.message = value,
            "log.target" => self.log_target = value,
            n if n.starts_with("log.") => {}
            n => self.fields.push(format!("{n}={value}")),
        }
    }
}

impl tracing::field::Visit for RecordText {
    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        self.put(field.name(), value.to_string());
    }

    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        self.put(field.name(), format!("{value:?}"));
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for PerPacketNoise {
    fn event_enabled(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) -> bool {
        const SENDER: &str = "rustdds::network::udp_sender";
        const RECEIVER: &str = "rustdds::rtps::message_receiver";
        let own = event.metadata().target();
        if own != "log" && !own.starts_with("rustdds") {
            return true;
        }
        let mut text = RecordText::default();
        event.record(&mut text);
        let target = if own == "log" { text.log_target.as_str() } else { own };
        if target.starts_with(RECEIVER) && text.message.starts_with("Received an unprotected message") {
            return refusal_due();
        }
        if target.starts_with("rustdds") && (about_itself(&text.message) || own_clock_conflict(&text.message)) {
            return false;
        }
        !(target.starts_with(SENDER) && text.message.contains("Message size = "))
    }
}

/// The node's `/rosout` publisher, once the node exists.
static ROSOUT: OnceLock<NodeLoggingHandle> = OnceLock::new();

thread_local! {
    /// Set while a record is being published, so publishing never logs into itself.
    static IN_ROSOUT: Cell<bool> = const { Cell::new(false) };
}

/// From now on the node's own records (the `smoke_seg*` targets, at the levels the filter lets
/// through) are also published on `/rosout` as `rcl_interfaces/msg/Log`. The dependencies'
/// records are not: RustDDS may log while holding the locks a publish needs.
pub fn publish_to_rosout(handle: NodeLoggingHandle) {
    let _ = ROSOUT.set(handle);
}

struct RosoutLayer;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RosoutLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        let meta = event.metadata();
        let Some(handle) = ROSOUT.get() else { return };
        if !meta.target().starts_with("smoke_seg") || IN_ROSOUT.get() {
            return;
        }
        IN_ROSOUT.set(true);
        let mut text = RecordText::default();
        event.record(&mut text);
        let msg = if text.fields.is_empty() {
            text.message
        } else {
            format!("{} ({})", text.message, text.fields.join(", "))
        };
        let level = match *meta.level() {
            tracing::Level::ERROR => LogLevel::Error,
            tracing::Level::WARN => LogLevel::Warn,
            tracing::Level::INFO => LogLevel::Info,
            _ => LogLevel::Debug,
        };
        if let Some(writer) = handle.rosout_writer().as_ref() {
            let _ = writer.publish(Log {
                stamp: Time::from(ROSTime::from_nanos(smoke_seg_core::clock::now().as_nanos())),
                level: level as u8,
                name: handle.base_name().to_string(),
                msg,
                file: meta.file().unwrap_or_default().to_string(),
                function: meta.target().to_string(),
                line: meta.line().unwrap_or_default(),
            });
        }
        IN_ROSOUT.set(false);
    }
}

/// A program's start: its ROS command line parsed and the logging it asks for installed (the
/// node's name, else `default_node`, names the node's own logger); the message to print before
/// exiting with status 2 otherwise.
pub fn start(
    args: impl IntoIterator<Item = String>,
    default_node: &str,
) -> Result<smoke_seg_core::ros_args::RosArgs, String> {
    let args = smoke_seg_core::ros_args::parse(args).map_err(|e| e.to_string())?;
    let directives = filter_directives(&args.log_levels, args.node_name.as_deref().unwrap_or(default_node))
        .map_err(|e| e.to_string())?;
    init(&directives);
    Ok(args)
}

/// Installs the stderr subscriber: `RUST_LOG` when set, else `directives`.
pub fn init(directives: &str) {
    use std::io::IsTerminal as _;
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    let filter = std::env::var("RUST_LOG").unwrap_or_else(|_| directives.to_string());
    let fmt = tracing_subscriber::fmt::layer().with_ansi(std::io::stderr().is_terminal()).with_writer(std::io::stderr);
    tracing_subscriber::registry()
        .with(tracing_subscriber::EnvFilter::new(filter))
        .with(PerPacketNoise)
        .with(fmt)
        .with(RosoutLayer)
        .init();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn defaults_keep_dependencies_at_warn() {
        let d = filter_directives(&[], "smoke_seg_node").expect("directives");
        assert!(d.starts_with("warn,"), "{d}");
        assert!(d.contains("smoke_seg_node=info") && d.contains("smoke_seg_infer=info"), "{d}");
    }

    #[test]
    fn ros_style_levels_set_the_node_or_one_logger() {
        let d = filter_directives(&s(&["DEBUG", "rustdds:=info", "detector:=error"]), "detector").expect("d");
        assert!(d.starts_with("warn,"), "a bare level leaves the dependencies at WARN: {d}");
        assert!(d.contains("smoke_seg_node=error"), "the node's own name:=LEVEL wins, later: {d}");
        assert!(d.ends_with("rustdds=info"), "{d}");
        let quiet = filter_directives(&s(&["fatal"]), "n").expect("d");
        assert!(quiet.starts_with("error,") && quiet.contains("smoke_seg_node=error"), "{quiet}");
        assert_eq!(filter_directives(&s(&["loud"]), "n"), Err(LogLevelError::Level("loud".into())));
        assert!(matches!(filter_directives(&s(&[":=info"]), "n"), Err(LogLevelError::EmptyName(_))));
    }

    #[test]
    fn datagram_size_notes_are_dropped_and_refusals_of_unprotected_packets_rate_limited() {
        use std::sync::{Arc, Mutex};
        use tracing_subscriber::layer::SubscriberExt as _;
        let buf = Arc::new(Mutex::new(Vec::<u8>::new()));
        let sink = buf.clone();
        let writer = move || Sink(sink.clone());
        let sub = tracing_subscriber::registry()
            .with(PerPacketNoise)
            .with(tracing_subscriber::fmt::layer().with_ansi(false).with_writer(writer));
        tracing::subscriber::with_default(sub, || {
            tracing::warn!(target: "rustdds::network::udp_sender", "send_to_locator: Message size = {}", 65348);
            tracing::warn!(target: "rustdds::network::udp_sender", "raw_send: to 127.0.0.1 : refused");
            tracing::warn!(target: "smoke_seg_node::ros", "Message size = 1 of ours");
            for i in 0..50 {
                tracing::error!(target: "rustdds::rtps::message_receiver", "Received an unprotected message number {i}");
            }
            tracing::error!(target: "rustdds::rtps::message_receiver", "Submessage decoding failed");
            let own = "GUID {86db3f3ac9e1e894b21abc96 EntityId {[0, 0, 4] EntityKind::READER_NO_KEY_USER_DEFINED}}";
            let same = "GUID {86db3f3ac9e1e894b21abc96 EntityId {[0, 0, 0] EntityKind::WRITER_NO_KEY_USER_DEFINED}}";
            let other = "GUID {cfea337b99ed9e4c1a53ba8f EntityId {[0, 0, 0] EntityKind::WRITER_NO_KEY_USER_DEFINED}}";
            tracing::warn!(target: "rustdds::rtps::dp_event_loop", "Local reader {own} and remote writer {same} have incompatible security, ignoring the remote.");
            tracing::warn!(target: "rustdds::rtps::dp_event_loop", "Local reader {own} and remote writer {other} are a real pair");
            let clock =
                "type was: \"rosgraph_msgs::msg::dds_::Clock_\" new type: \"builtin_interfaces::msg::dds_::Time_\"";
            tracing::error!(target: "rustdds::discovery::discovery_db", "Inconsistent topic update from {own}: {clock}");
            tracing::error!(target: "rustdds::discovery::discovery_db", "Inconsistent topic update from {own}: type was: \"a\" new type: \"b\"");
        });
        let text = String::from_utf8(buf.lock().map(|b| b.clone()).unwrap_or_default()).unwrap_or_default();
        assert!(!text.contains("65348"), "{text}");
        assert!(text.contains("raw_send") && text.contains("of ours"), "{text}");
        assert_eq!(text.matches("Received an unprotected message").count(), 1, "refusals once per 10 s: {text}");
        assert!(text.contains("number 0") && text.contains("Submessage decoding failed"), "{text}");
        assert!(!text.contains("incompatible security"), "its own endpoints' notes are dropped: {text}");
        assert!(text.contains("a real pair"), "two participants' endpoints still show: {text}");
        assert_eq!(
            text.matches("Inconsistent topic update").count(),
            1,
            "only /clock's own conflict is dropped: {text}"
        );
    }

    struct Sink(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

    impl std::io::Write for Sink {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            if let Ok(mut v) = self.0.lock() {
                v.extend_from_slice(b);
            }
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
}
