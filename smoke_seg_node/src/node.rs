//! The node's top level: the configuration to a running node, until SIGINT/SIGTERM. Plain: the
//! model loaded, [`crate::ros::Pipeline`] started and active, this loop serving the parameter
//! services; managed (`-p managed:=true`): [`crate::managed`]'s loop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context as _, Result};
use ros2_client::dds::rustdds::mio1::{Events, Poll};

use crate::dds::{diagnostics_publisher, follow_clock, start_node, POLL};
use crate::live_params::LiveParams;
use crate::param_services::ParamServices;
use crate::ros::{open_model, Pipeline};
use smoke_seg_core::params::NodeConfig;

/// Set by SIGINT/SIGTERM.
fn interrupted() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || f.store(true, Ordering::Relaxed)).context("installing the SIGINT/SIGTERM handler")?;
    Ok(flag)
}

/// Runs the node until SIGINT/SIGTERM: configured and active from the start, or (`managed`)
/// as a lifecycle node that waits for `configure`.
pub fn run(cfg: NodeConfig) -> Result<()> {
    let stop = interrupted()?;
    // A model that cannot load stops start-up before any DDS traffic.
    let model = if cfg.startup.managed { None } else { Some(open_model(&cfg)?) };
    let live = LiveParams::new(cfg.tunables.clone());
    let mut ros = start_node(&cfg.namespace, &cfg.node_name, live.node_options(&cfg))?;
    live.mark_started();
    crate::logging::publish_to_rosout(ros.node.logging_handle());
    let fq = cfg.fully_qualified_name();
    let Some(model) = model else {
        tracing::info!(node = %fq, "unconfigured (managed: waiting for configure)");
        // the managed loop serves the parameter services with the lifecycle ones
        let served = crate::managed::run(&cfg, &ros.context, &mut ros.node, &live, &stop);
        ros.close();
        return served;
    };
    let mut params = ParamServices::open(&mut ros.node, &cfg)?;
    let diagnostics = Arc::new(diagnostics_publisher(&mut ros.node, &cfg)?);
    let pipeline = Pipeline::start(&cfg, &ros.context, &mut ros.node, &live, model, diagnostics)?;
    pipeline.set_active(true);
    tracing::info!(node = %fq, "running");
    let mut poll = Poll::new().context("creating a poller")?;
    params.register(poll.registry(), 0).context("polling the parameter services")?;
    let mut events = Events::with_capacity(8);
    let mut clock = None;
    follow_clock(&mut ros.node, &mut clock);
    while !stop.load(Ordering::Relaxed) {
        let _ = poll.poll(&mut events, Some(POLL));
        params.serve(&ros.node, &live);
        follow_clock(&mut ros.node, &mut clock);
    }
    pipeline.stop();
    drop(params);
    if let Some(c) = clock {
        c.stop();
    }
    ros.close();
    Ok(())
}
