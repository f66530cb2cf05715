//! The levels `/diagnostics` reports, as `diagnostic_updater` users read them: from what happened
//! in a recent window (`diagnostics_window` seconds), never from totals since start-up, so a level
//! comes back to OK once its cause is gone. Pure (no DDS): [`crate::pipeline::Stats`] records the
//! events, the output thread asks for the statuses.
//!
//! * The pipeline: ERROR while an inference failed within the window, WARN while a bad input was
//!   dropped within it, else OK; frames replaced by newer ones (the newest frame wins when the
//!   camera is faster than the model) are the normal case, reported as a share, not a level.
//! * Each input: STALE when no message came for `stale_after` seconds (or none since start-up,
//!   once `stale_after` has passed), WARN when `expected_input_rate` is set and the window's rate is
//!   more than [`RATE_TOLERANCE`] below it, else OK.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use smoke_seg_msgs::diagnostic_msgs::DiagnosticStatus;

/// How far below `expected_input_rate` an input's rate may fall before it is WARN (a share of the
/// expected rate: diagnostic_updater's `FrequencyStatusParam` default).
pub const RATE_TOLERANCE: f64 = 0.1;

/// The window and limits of the levels (start-up parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthConfig {
    pub window: Duration,
    pub stale_after: Duration,
    /// Hz; 0: not checked.
    pub expected_rate: f64,
}

/// When something happened, kept for one window.
#[derive(Debug, Default)]
struct Events(VecDeque<Instant>);

impl Events {
    fn push(&mut self, n: u64, now: Instant, window: Duration) {
        for _ in 0..n.min(100_000) {
            self.0.push_back(now);
        }
        self.prune(now, window);
    }

    fn prune(&mut self, now: Instant, window: Duration) {
        while self.0.front().is_some_and(|t| now.saturating_duration_since(*t) > window) {
            self.0.pop_front();
        }
    }

    fn count(&mut self, now: Instant, window: Duration) -> usize {
        self.prune(now, window);
        self.0.len()
    }
}

#[derive(Debug)]
struct Input {
    topic: String,
    received: Events,
    last: Option<Instant>,
    /// Whether its last processed frame raised its alert.
    alert: bool,
}

/// One status: its level, message and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    pub level: u8,
    pub message: String,
    pub values: Vec<(&'static str, String)>,
}

/// The recent events of the pipeline and of each input.
#[derive(Debug)]
pub struct Health {
    cfg: HealthConfig,
    started: Instant,
    inputs: Vec<Input>,
    received: Events,
    processed: Events,
    dropped: Events,
    bad: Events,
    inference_errors: Events,
}

impl Health {
    pub fn new(cfg: HealthConfig, topics: &[String], now: Instant) -> Self {
        let inputs = topics
            .iter()
            .map(|t| Input { topic: t.clone(), received: Events::default(), last: None, alert: false })
            .collect();
        Health {
            cfg,
            started: now,
            inputs,
            received: Events::default(),
            processed: Events::default(),
            dropped: Events::default(),
            bad: Events::default(),
            inference_errors: Events::default(),
        }
    }

    /// `n` messages of input `input` arrived (bad ones too).
    pub fn received(&mut self, input: usize, n: u64, now: Instant) {
        let w = self.cfg.window;
        self.received.push(n, now, w);
        if let Some(i) = self.inputs.get_mut(input) {
            i.received.push(n, now, w);
            i.last = Some(now);
        }
    }

    /// Input `input` is alive (messages taken while inactive), without counting them received.
    pub fn alive(&mut self, input: usize, n: u64, now: Instant) {
        if let Some(i) = self.inputs.get_mut(input) {
            i.received.push(n, now, self.cfg.window);
            i.last = Some(now);
        }
    }

    pub fn set_alert(&mut self, input: usize, active: bool) {
        if let Some(i) = self.inputs.get_mut(input) {
            i.alert = active;
        }
    }

    /// Whether any input's alert is raised.
    pub fn any_alert(&self) -> bool {
        self.inputs.iter().any(|i| i.alert)
    }

    pub fn processed(&mut self, now: Instant) {
        self.processed.push(1, now, self.cfg.window);
    }

    pub fn dropped(&mut self, n: u64, now: Instant) {
        self.dropped.push(n, now, self.cfg.window);
    }

    pub fn bad(&mut self, now: Instant) {
        self.bad.push(1, now, self.cfg.window);
    }

    pub fn inference_error(&mut self, now: Instant) {
        self.inference_errors.push(1, now, self.cfg.window);
    }

    /// The window's length so far: shorter than `window` just after start-up.
    fn span(&self, now: Instant) -> f64 {
        now.saturating_duration_since(self.started).min(self.cfg.window).as_secs_f64().max(1e-3)
    }

    /// The pipeline's level (`active`: a managed node that is not active says so, at OK).
    pub fn pipeline(&mut self, now: Instant, active: bool) -> Level {
        let w = self.cfg.window;
        let (secs, span) = (w.as_secs_f64(), self.span(now));
        let received = self.received.count(now, w);
        let dropped = self.dropped.count(now, w);
        let (bad, failed) = (self.bad.count(now, w), self.inference_errors.count(now, w));
        let values = vec![
            ("window_s", format!("{secs:.1}")),
            ("window_processed_rate_hz", format!("{:.2}", self.processed.count(now, w) as f64 / span)),
            ("window_drop_share", format!("{:.2}", if received == 0 { 0.0 } else { dropped as f64 / received as f64 })),
            ("window_bad_inputs", bad.to_string()),
            ("window_inference_errors", failed.to_string()),
        ];
        let (level, message) = if !active {
            (DiagnosticStatus::OK, "inactive: inputs are taken and dropped until activate".to_string())
        } else if failed > 0 {
            (DiagnosticStatus::ERROR, format!("{failed} inference failures in the last {secs:.0} s"))
        } else if bad > 0 {
            (DiagnosticStatus::WARN, format!("{bad} bad inputs dropped in the last {secs:.0} s"))
        } else {
            (DiagnosticStatus::OK, "running".to_string())
        };
        Level { level, message, values }
    }

    /// The topics of the inputs, in order.
    pub fn topics(&self) -> impl Iterator<Item = &str> {
        self.inputs.iter().map(|i| i.topic.as_str())
    }

    /// Input `index`'s level.
    pub fn input(&mut self, index: usize, now: Instant) -> Option<Level> {
        let (cfg, span, up) = (self.cfg, self.span(now), now.saturating_duration_since(self.started));
        let input = self.inputs.get_mut(index)?;
        let rate = input.received.count(now, cfg.window) as f64 / span;
        let silent = input.last.map(|t| now.saturating_duration_since(t));
        let mut values = vec![
            ("topic", input.topic.clone()),
            ("window_rate_hz", format!("{rate:.2}")),
            ("alert_active", input.alert.to_string()),
        ];
        if let Some(s) = silent {
            values.push(("since_last_message_s", format!("{:.1}", s.as_secs_f64())));
        }
        if cfg.expected_rate > 0.0 {
            values.push(("expected_rate_hz", format!("{:.2}", cfg.expected_rate)));
        }
        let stale = cfg.stale_after.as_secs_f64();
        let (level, message) = match silent {
            None if up >= cfg.stale_after => {
                (DiagnosticStatus::STALE, format!("no message since start-up ({:.0} s)", up.as_secs_f64()))
            }
            Some(s) if s >= cfg.stale_after => {
                (DiagnosticStatus::STALE, format!("no message for {:.1} s (stale_after {stale:.1} s)", s.as_secs_f64()))
            }
            None => (DiagnosticStatus::OK, "waiting for the first message".to_string()),
            Some(_) if cfg.expected_rate > 0.0 && rate < cfg.expected_rate * (1.0 - RATE_TOLERANCE) => {
                (DiagnosticStatus::WARN, format!("{rate:.2} Hz, below the expected {:.2} Hz", cfg.expected_rate))
            }
            Some(_) => (DiagnosticStatus::OK, format!("{rate:.2} Hz")),
        };
        Some(Level { level, message, values })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Duration = Duration::from_secs(1);

    fn health(expected_rate: f64) -> (Health, Instant) {
        let t0 = Instant::now();
        let cfg = HealthConfig { window: 10 * S, stale_after: 3 * S, expected_rate };
        (Health::new(cfg, &["/a/image_raw".to_string(), "/b/image_raw".to_string()], t0), t0)
    }

    #[test]
    fn a_silent_input_goes_stale_and_comes_back() {
        let (mut h, t0) = health(0.0);
        assert_eq!(h.input(0, t0 + S).map(|l| l.level), Some(DiagnosticStatus::OK), "waiting, not yet stale");
        assert_eq!(h.input(0, t0 + 4 * S).map(|l| l.level), Some(DiagnosticStatus::STALE), "nothing since start-up");
        for k in 0..20 {
            h.received(0, 1, t0 + 4 * S + k * S / 4);
        }
        let at = t0 + 9 * S;
        assert_eq!(h.input(0, at).map(|l| l.level), Some(DiagnosticStatus::OK));
        assert_eq!(h.input(1, at).map(|l| l.level), Some(DiagnosticStatus::STALE), "each input its own status");
        let later = at + 4 * S;
        let l = h.input(0, later).expect("input 0");
        assert_eq!(l.level, DiagnosticStatus::STALE, "{l:?}");
        assert!(l.message.contains("no message for"), "{l:?}");
        h.received(0, 1, later);
        assert_eq!(h.input(0, later).map(|l| l.level), Some(DiagnosticStatus::OK));
        assert!(h.input(2, later).is_none());
    }

    #[test]
    fn a_slow_input_warns_against_the_expected_rate() {
        let (mut h, t0) = health(10.0);
        for k in 0..100 {
            h.received(0, 1, t0 + k * S / 10);
        }
        assert_eq!(h.input(0, t0 + 10 * S).map(|l| l.level), Some(DiagnosticStatus::OK), "10 Hz");
        for k in 0..50 {
            h.received(0, 1, t0 + 10 * S + k * S / 5);
        }
        let l = h.input(0, t0 + 20 * S).expect("input");
        assert_eq!(l.level, DiagnosticStatus::WARN, "5 Hz of an expected 10: {l:?}");
    }

    #[test]
    fn pipeline_levels_come_from_the_window_not_the_totals() {
        let (mut h, t0) = health(0.0);
        h.received(0, 30, t0);
        h.dropped(20, t0);
        let l = h.pipeline(t0 + S, true);
        assert_eq!(l.level, DiagnosticStatus::OK, "dropped frames are normal: {l:?}");
        assert!(l.values.contains(&("window_drop_share", "0.67".to_string())), "{l:?}");
        h.bad(t0 + S);
        assert_eq!(h.pipeline(t0 + 2 * S, true).level, DiagnosticStatus::WARN);
        h.inference_error(t0 + 3 * S);
        assert_eq!(h.pipeline(t0 + 4 * S, true).level, DiagnosticStatus::ERROR);
        assert_eq!(h.pipeline(t0 + 12 * S, true).level, DiagnosticStatus::ERROR, "the bad input left, the failure not");
        assert_eq!(h.pipeline(t0 + 14 * S, true).level, DiagnosticStatus::OK, "both left the window");
        let l = h.pipeline(t0 + 14 * S, false);
        assert!(l.level == DiagnosticStatus::OK && l.message.starts_with("inactive"), "{l:?}");
    }
}
