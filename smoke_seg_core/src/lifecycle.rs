//! The ROS 2 managed-node state machine (the lifecycle of rcl_lifecycle), without DDS: the
//! primary states, which transition a `ChangeState` request asks for from each, the transition
//! state it passes through, and the state each outcome leads to. `smoke_seg_node::managed` serves it on the
//! `lifecycle_msgs` services and publishes each step on `~/transition_event`.

use smoke_seg_msgs::lifecycle_msgs::{State, Transition, TransitionDescription, TransitionEvent};

/// A primary state of a managed node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primary {
    Unconfigured,
    Inactive,
    Active,
    Finalized,
}

/// What the node does in a transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Configure,
    Cleanup,
    Activate,
    Deactivate,
    Shutdown,
}

fn state(id: u8) -> State {
    let label = match id {
        State::PRIMARY_STATE_UNCONFIGURED => "unconfigured",
        State::PRIMARY_STATE_INACTIVE => "inactive",
        State::PRIMARY_STATE_ACTIVE => "active",
        State::PRIMARY_STATE_FINALIZED => "finalized",
        State::TRANSITION_STATE_CONFIGURING => "configuring",
        State::TRANSITION_STATE_CLEANINGUP => "cleaningup",
        State::TRANSITION_STATE_SHUTTINGDOWN => "shuttingdown",
        State::TRANSITION_STATE_ACTIVATING => "activating",
        State::TRANSITION_STATE_DEACTIVATING => "deactivating",
        State::TRANSITION_STATE_ERRORPROCESSING => "errorprocessing",
        _ => "unknown",
    };
    State { id, label: label.into() }
}

fn transition(id: u8) -> Transition {
    let label = match id {
        Transition::TRANSITION_CONFIGURE => "configure",
        Transition::TRANSITION_CLEANUP => "cleanup",
        Transition::TRANSITION_ACTIVATE => "activate",
        Transition::TRANSITION_DEACTIVATE => "deactivate",
        Transition::TRANSITION_UNCONFIGURED_SHUTDOWN
        | Transition::TRANSITION_INACTIVE_SHUTDOWN
        | Transition::TRANSITION_ACTIVE_SHUTDOWN => "shutdown",
        id if id % 10 == 0 => "transition_success",
        id if id % 10 == 1 => "transition_failure",
        _ => "transition_error",
    };
    Transition { id, label: label.into() }
}

impl Primary {
    pub fn state(self) -> State {
        state(match self {
            Primary::Unconfigured => State::PRIMARY_STATE_UNCONFIGURED,
            Primary::Inactive => State::PRIMARY_STATE_INACTIVE,
            Primary::Active => State::PRIMARY_STATE_ACTIVE,
            Primary::Finalized => State::PRIMARY_STATE_FINALIZED,
        })
    }

    /// The transitions a `ChangeState` may ask for here: `(transition id, step)`.
    fn transitions(self) -> &'static [(u8, Step)] {
        match self {
            Primary::Unconfigured => &[
                (Transition::TRANSITION_CONFIGURE, Step::Configure),
                (Transition::TRANSITION_UNCONFIGURED_SHUTDOWN, Step::Shutdown),
            ],
            Primary::Inactive => &[
                (Transition::TRANSITION_CLEANUP, Step::Cleanup),
                (Transition::TRANSITION_ACTIVATE, Step::Activate),
                (Transition::TRANSITION_INACTIVE_SHUTDOWN, Step::Shutdown),
            ],
            Primary::Active => &[
                (Transition::TRANSITION_DEACTIVATE, Step::Deactivate),
                (Transition::TRANSITION_ACTIVE_SHUTDOWN, Step::Shutdown),
            ],
            Primary::Finalized => &[],
        }
    }

    /// The step a request asks for, by id, or by label when the id is 0 (as rclcpp allows).
    pub fn step_for(self, t: &Transition) -> Option<(u8, Step)> {
        self.transitions().iter().copied().find(
            |(id, _)| {
                if t.id == 0 {
                    transition(*id).label == t.label
                } else {
                    *id == t.id
                }
            },
        )
    }

    /// `GetAvailableTransitions` from here.
    pub fn available(self) -> Vec<TransitionDescription> {
        self.transitions()
            .iter()
            .map(|(id, step)| TransitionDescription {
                transition: transition(*id),
                start_state: self.state(),
                goal_state: step.transition_state(),
            })
            .collect()
    }
}

impl Step {
    /// The transition state the node is in while the step runs.
    pub fn transition_state(self) -> State {
        state(match self {
            Step::Configure => State::TRANSITION_STATE_CONFIGURING,
            Step::Cleanup => State::TRANSITION_STATE_CLEANINGUP,
            Step::Activate => State::TRANSITION_STATE_ACTIVATING,
            Step::Deactivate => State::TRANSITION_STATE_DEACTIVATING,
            Step::Shutdown => State::TRANSITION_STATE_SHUTTINGDOWN,
        })
    }

    /// Where the step leads from `from`, and the transition that reports it.
    pub fn outcome(self, from: Primary, ok: bool) -> (Primary, u8) {
        match (self, ok) {
            (Step::Configure, true) => (Primary::Inactive, Transition::TRANSITION_ON_CONFIGURE_SUCCESS),
            (Step::Configure, false) => (Primary::Unconfigured, Transition::TRANSITION_ON_CONFIGURE_FAILURE),
            (Step::Cleanup, true) => (Primary::Unconfigured, Transition::TRANSITION_ON_CLEANUP_SUCCESS),
            (Step::Cleanup, false) => (from, Transition::TRANSITION_ON_CLEANUP_FAILURE),
            (Step::Activate, true) => (Primary::Active, Transition::TRANSITION_ON_ACTIVATE_SUCCESS),
            (Step::Activate, false) => (Primary::Inactive, Transition::TRANSITION_ON_ACTIVATE_FAILURE),
            (Step::Deactivate, true) => (Primary::Inactive, Transition::TRANSITION_ON_DEACTIVATE_SUCCESS),
            (Step::Deactivate, false) => (from, Transition::TRANSITION_ON_DEACTIVATE_FAILURE),
            (Step::Shutdown, true) => (Primary::Finalized, Transition::TRANSITION_ON_SHUTDOWN_SUCCESS),
            (Step::Shutdown, false) => (Primary::Finalized, Transition::TRANSITION_ON_SHUTDOWN_FAILURE),
        }
    }
}

/// The two `~/transition_event`s of one transition: into its transition state, then out of it.
pub fn events(from: Primary, requested: u8, step: Step, ok: bool, timestamp: u64) -> [TransitionEvent; 2] {
    let (to, outcome) = step.outcome(from, ok);
    [
        TransitionEvent {
            timestamp,
            transition: transition(requested),
            start_state: from.state(),
            goal_state: step.transition_state(),
        },
        TransitionEvent {
            timestamp,
            transition: transition(outcome),
            start_state: step.transition_state(),
            goal_state: to.state(),
        },
    ]
}

/// `GetAvailableStates`: every primary and transition state.
pub fn all_states() -> Vec<State> {
    [1, 2, 3, 4, 10, 11, 12, 13, 14, 15].into_iter().map(state).collect()
}

/// `GetTransitionGraph`: the requestable transitions of every primary state.
pub fn graph() -> Vec<TransitionDescription> {
    [Primary::Unconfigured, Primary::Inactive, Primary::Active].into_iter().flat_map(Primary::available).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_standard_cycle_and_refusals() {
        let t = |id| Transition { id, label: String::new() };
        let (id, step) = Primary::Unconfigured.step_for(&t(Transition::TRANSITION_CONFIGURE)).expect("configure");
        assert_eq!((id, step), (1, Step::Configure));
        assert_eq!(step.outcome(Primary::Unconfigured, true).0, Primary::Inactive);
        assert_eq!(step.outcome(Primary::Unconfigured, false).0, Primary::Unconfigured);
        assert!(Primary::Unconfigured.step_for(&t(Transition::TRANSITION_ACTIVATE)).is_none());
        assert!(Primary::Active.step_for(&t(Transition::TRANSITION_CONFIGURE)).is_none());
        assert_eq!(Primary::Active.step_for(&t(7)), Some((7, Step::Shutdown)));
        assert!(Primary::Finalized.available().is_empty());
        // by label, as `ros2 lifecycle set /node activate` may send it
        let by_label = Transition { id: 0, label: "activate".into() };
        assert_eq!(Primary::Inactive.step_for(&by_label), Some((3, Step::Activate)));
        let shutdown = Transition { id: 0, label: "shutdown".into() };
        assert_eq!(Primary::Inactive.step_for(&shutdown), Some((6, Step::Shutdown)));
    }

    #[test]
    fn events_pass_through_the_transition_state() {
        let [a, b] = events(Primary::Inactive, 3, Step::Activate, true, 5);
        assert_eq!((a.start_state.label.as_str(), a.goal_state.label.as_str()), ("inactive", "activating"));
        assert_eq!((b.transition.id, b.goal_state.id), (30, State::PRIMARY_STATE_ACTIVE));
        assert_eq!(b.transition.label, "transition_success");
        assert_eq!(graph().len(), 7);
        assert_eq!(all_states().len(), 10);
    }
}
