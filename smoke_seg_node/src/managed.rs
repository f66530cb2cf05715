//! The node as a ROS 2 managed (lifecycle) node (`-p managed:=true`): the five `lifecycle_msgs`
//! services (`~/change_state`, `~/get_state`, `~/get_available_states`,
//! `~/get_available_transitions`, `~/get_transition_graph`) and `~/transition_event`, driving
//! [`smoke_seg_core::lifecycle`]'s state machine over a [`Pipeline`]: configure loads the model and makes
//! the topics, activate starts publishing, deactivate stops it, cleanup drops the model and
//! topics, shutdown ends the node.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::History;
use ros2_client::service::Server;
use ros2_client::{Context, Node, Publisher, QosProfile};
use smoke_seg_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use smoke_seg_msgs::lifecycle_msgs::{
    ChangeStateRequest, ChangeStateResponse, EmptyRequest, GetAvailableStatesResponse, GetAvailableTransitionsResponse,
    GetStateResponse, TransitionEvent,
};
use smoke_seg_msgs::std_msgs::Header;

use crate::dds::{diagnostics_publisher, publisher, service, POLL};
use crate::live_params::LiveParams;
use crate::param_services::ParamServices;
use crate::ros::{open_model, Pipeline};
use smoke_seg_core::lifecycle::{self, Primary, Step};
use smoke_seg_core::params::NodeConfig;

/// The lifecycle services and event topic of one node.
struct Services {
    change_state: Server<ChangeStateRequest, ChangeStateResponse>,
    get_state: Server<EmptyRequest, GetStateResponse>,
    available_states: Server<EmptyRequest, GetAvailableStatesResponse>,
    available_transitions: Server<EmptyRequest, GetAvailableTransitionsResponse>,
    transition_graph: Server<EmptyRequest, GetAvailableTransitionsResponse>,
    events: Publisher<TransitionEvent>,
}

impl Services {
    fn open(node: &mut Node, cfg: &NodeConfig) -> Result<Self> {
        let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
        Ok(Services {
            change_state: service(node, cfg, "change_state", "lifecycle_msgs", "ChangeState")?,
            get_state: service(node, cfg, "get_state", "lifecycle_msgs", "GetState")?,
            available_states: service(node, cfg, "get_available_states", "lifecycle_msgs", "GetAvailableStates")?,
            available_transitions: service(
                node,
                cfg,
                "get_available_transitions",
                "lifecycle_msgs",
                "GetAvailableTransitions",
            )?,
            transition_graph: service(node, cfg, "get_transition_graph", "lifecycle_msgs", "GetTransitionGraph")?,
            events: publisher(node, cfg, "~/transition_event", &qos)?,
        })
    }

    fn register(&mut self, poll: &Poll) -> Result<()> {
        let r = poll.registry();
        r.register(&mut self.change_state, Token(0), Interest::READABLE)?;
        r.register(&mut self.get_state, Token(1), Interest::READABLE)?;
        r.register(&mut self.available_states, Token(2), Interest::READABLE)?;
        r.register(&mut self.available_transitions, Token(3), Interest::READABLE)?;
        r.register(&mut self.transition_graph, Token(4), Interest::READABLE)?;
        Ok(())
    }

    /// Answers the read-only queries waiting.
    fn answer_queries(&self, state: Primary) {
        use crate::dds::{sent, serve_requests};
        serve_requests(
            "get_state",
            || self.get_state.receive_request(),
            |(id, _)| {
                sent("get_state", self.get_state.send_response(id, GetStateResponse { current_state: state.state() }));
            },
        );
        serve_requests(
            "get_available_states",
            || self.available_states.receive_request(),
            |(id, _)| {
                let r = GetAvailableStatesResponse { available_states: lifecycle::all_states() };
                sent("get_available_states", self.available_states.send_response(id, r));
            },
        );
        serve_requests(
            "get_available_transitions",
            || self.available_transitions.receive_request(),
            |(id, _)| {
                let r = GetAvailableTransitionsResponse { available_transitions: state.available() };
                sent("get_available_transitions", self.available_transitions.send_response(id, r));
            },
        );
        serve_requests(
            "get_transition_graph",
            || self.transition_graph.receive_request(),
            |(id, _)| {
                let r = GetAvailableTransitionsResponse { available_transitions: lifecycle::graph() };
                sent("get_transition_graph", self.transition_graph.send_response(id, r));
            },
        );
    }
}

/// What the node needs to make and drop its pipeline.
struct Machine<'a> {
    cfg: &'a NodeConfig,
    context: &'a Context,
    node: &'a mut Node,
    live: &'a Arc<LiveParams>,
    /// The node's `/diagnostics`: the pipeline's while there is one, else this loop's.
    diagnostics: Arc<Publisher<DiagnosticArray>>,
    pipeline: Option<Pipeline>,
    state: Primary,
}

impl Machine<'_> {
    /// Runs one step's work; whether it succeeded.
    fn work(&mut self, step: Step) -> bool {
        match step {
            Step::Configure => match open_model(self.cfg).and_then(|model| {
                Pipeline::start(self.cfg, self.context, self.node, self.live, model, self.diagnostics.clone())
            }) {
                Ok(p) => {
                    self.pipeline = Some(p);
                    true
                }
                Err(e) => {
                    tracing::error!("configure failed, still unconfigured: {e:#}");
                    false
                }
            },
            Step::Activate | Step::Deactivate => {
                self.pipeline.as_ref().map(|p| p.set_active(step == Step::Activate)).is_some()
            }
            Step::Cleanup | Step::Shutdown => {
                if let Some(p) = self.pipeline.take() {
                    p.stop();
                }
                true
            }
        }
    }

    /// Serves one `ChangeState` request: refused when not available from this state.
    fn change_state(&mut self, req: &ChangeStateRequest, events: &Publisher<TransitionEvent>) -> bool {
        let Some((id, step)) = self.state.step_for(&req.transition) else {
            tracing::warn!(
                transition = req.transition.id,
                label = %req.transition.label,
                state = %self.state.state().label,
                "transition not available from this state"
            );
            return false;
        };
        let ok = self.work(step);
        let stamp = u64::try_from(smoke_seg_core::clock::now().as_nanos()).unwrap_or_default();
        for e in lifecycle::events(self.state, id, step, ok, stamp) {
            let _ = events.publish(e);
        }
        self.state = step.outcome(self.state, ok).0;
        tracing::info!(state = %self.state.state().label, "lifecycle transition {}", step_name(step));
        ok
    }
}

fn step_name(step: Step) -> &'static str {
    match step {
        Step::Configure => "configure",
        Step::Cleanup => "cleanup",
        Step::Activate => "activate",
        Step::Deactivate => "deactivate",
        Step::Shutdown => "shutdown",
    }
}

/// `/diagnostics` while there is no pipeline: the lifecycle state, at OK.
fn unconfigured(cfg: &NodeConfig, state: Primary) -> DiagnosticArray {
    let fq = cfg.fully_qualified_name();
    let status = DiagnosticStatus {
        level: DiagnosticStatus::OK,
        name: format!("{fq}: pipeline"),
        message: format!("{}: configure loads the model and opens the inputs", state.state().label),
        hardware_id: fq.clone(),
        values: vec![KeyValue { key: "lifecycle_state".into(), value: state.state().label }],
    };
    DiagnosticArray {
        header: Header { stamp: smoke_seg_core::clock::now(), frame_id: String::new() },
        status: vec![status],
    }
}

/// Serves the lifecycle until `shutdown` (or SIGINT/SIGTERM).
pub fn run(
    cfg: &NodeConfig,
    context: &Context,
    node: &mut Node,
    live: &Arc<LiveParams>,
    stop: &AtomicBool,
) -> Result<()> {
    let mut services = Services::open(node, cfg)?;
    let mut params = ParamServices::open(node, cfg)?;
    let mut poll = Poll::new().context("creating a poller")?;
    services.register(&poll).context("polling the lifecycle services")?;
    params.register(poll.registry(), 10).context("polling the parameter services")?;
    let mut events = Events::with_capacity(8);
    let diagnostics = Arc::new(diagnostics_publisher(node, cfg)?);
    let mut m = Machine { cfg, context, node, live, diagnostics, pipeline: None, state: Primary::Unconfigured };
    let period = Duration::from_secs_f64(cfg.startup.diagnostics_period);
    let mut next_diag = Instant::now();
    let mut clock = None;
    crate::dds::follow_clock(m.node, &mut clock);
    while !stop.load(Ordering::Relaxed) && m.state != Primary::Finalized {
        if m.pipeline.is_none() && Instant::now() >= next_diag {
            let _ = m.diagnostics.publish(unconfigured(cfg, m.state));
            next_diag = Instant::now() + period;
        }
        if poll.poll(&mut events, Some(POLL)).is_err() {
            continue;
        }
        crate::dds::serve_requests(
            "change_state",
            || services.change_state.receive_request(),
            |(id, req)| {
                let success = m.change_state(&req, &services.events);
                crate::dds::sent(
                    "change_state",
                    services.change_state.send_response(id, ChangeStateResponse { success }),
                );
            },
        );
        services.answer_queries(m.state);
        params.serve(m.node, m.live);
        crate::dds::follow_clock(m.node, &mut clock);
    }
    if let Some(p) = m.pipeline.take() {
        p.stop();
    }
    if let Some(c) = clock {
        c.stop();
    }
    // Let the last response and events leave before the participant goes.
    std::thread::sleep(Duration::from_millis(200));
    Ok(())
}
