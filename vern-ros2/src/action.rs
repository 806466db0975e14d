//! The bookkeeping of the `FollowPath` action server, without the middleware: which goal is
//! executing, how the ended ones ended, the result requests that wait for their goal to end,
//! and cancels. [`crate::node`] moves the action's requests and replies between DDS and a
//! [`Goals`]; the tests drive one directly.
//!
//! One goal executes at a time, as in Nav2's `controller_server`: a new goal takes the place
//! of the executing one, which is aborted (Nav2 aborts a preempted goal too). Ended goals are
//! kept, at most [`MAX_ENDED_GOALS`], so that a late result request is answered.
//!
//! # Examples
//! ```
//! use vern_ros2::action::{Goals, status};
//! use vern_ros2::controller::{GoalOutcome, GoalTicket};
//! let mut goals: Goals<u32, &str> = Goals::default();
//! goals.accepted(7, GoalTicket(1), 10.0);
//! // The client asks for the result: it waits for the goal to end.
//! assert!(goals.result_request(7, "client a").is_none());
//! let replies = goals.on_outcome(GoalTicket(1), &GoalOutcome::Reached);
//! assert_eq!(replies.len(), 1);
//! assert_eq!((replies[0].0, replies[0].1), ("client a", status::SUCCEEDED));
//! assert_eq!(goals.statuses(), vec![(7, 10.0, status::SUCCEEDED)]);
//! ```

use std::collections::VecDeque;

use crate::controller::{AbortReason, GoalOutcome, GoalTicket};
use crate::msg::{FollowPathResult, follow_path};

/// `action_msgs/GoalStatus`'s values.
pub mod status {
    /// An unknown goal.
    pub const UNKNOWN: i8 = 0;
    /// Executing.
    pub const EXECUTING: i8 = 2;
    /// Canceling.
    pub const CANCELING: i8 = 3;
    /// Reached.
    pub const SUCCEEDED: i8 = 4;
    /// Canceled.
    pub const CANCELED: i8 = 5;
    /// Aborted.
    pub const ABORTED: i8 = 6;
}

/// `action_msgs/srv/CancelGoal`'s return codes.
pub mod cancel_code {
    /// Goals are canceling.
    pub const NONE: i8 = 0;
    /// Nothing to cancel.
    pub const REJECTED: i8 = 1;
    /// No goal of that id.
    pub const UNKNOWN_GOAL_ID: i8 = 2;
    /// The goal has ended already.
    pub const GOAL_TERMINATED: i8 = 3;
}

/// The most ended goals kept for late result requests.
pub const MAX_ENDED_GOALS: usize = 32;
/// The most result requests waiting for their goal; more are answered at once with the
/// goal's status and an empty result.
pub const MAX_WAITING: usize = 64;

#[derive(Clone, Debug, PartialEq)]
struct Executing<Id> {
    id: Id,
    ticket: GoalTicket,
    accepted: f64,
}

#[derive(Clone, Debug, PartialEq)]
struct Ended<Id> {
    id: Id,
    accepted: f64,
    status: i8,
    result: FollowPathResult,
}

/// The goals of one action server; `Id` is the goal id, `W` a waiting result request's
/// handle (the middleware's request id).
#[derive(Clone, Debug)]
pub struct Goals<Id, W> {
    executing: Option<Executing<Id>>,
    ended: VecDeque<Ended<Id>>,
    waiting: Vec<(Id, W)>,
    changed: bool,
}

impl<Id, W> Default for Goals<Id, W> {
    fn default() -> Self {
        Self {
            executing: None,
            ended: VecDeque::new(),
            waiting: Vec::new(),
            changed: false,
        }
    }
}

/// A result reply: the request's handle, the goal's status and its result.
pub type Reply<W> = (W, i8, FollowPathResult);

/// What a cancel request decided.
#[derive(Clone, Debug, PartialEq)]
pub struct Cancel<Id> {
    /// The return code ([`cancel_code`]).
    pub code: i8,
    /// The goals canceling, with the time each was accepted, s.
    pub canceling: Vec<(Id, f64)>,
    /// The controller's goal to cancel, if one.
    pub ticket: Option<GoalTicket>,
}

/// A goal's status and result for how it ended.
pub fn result_of(outcome: &GoalOutcome) -> (i8, FollowPathResult) {
    let result = |code: u16, msg: &str| FollowPathResult {
        error_code: code,
        error_msg: msg.to_owned(),
        ..FollowPathResult::default()
    };
    match outcome {
        GoalOutcome::Reached => (status::SUCCEEDED, result(follow_path::NONE, "")),
        GoalOutcome::Canceled => (status::CANCELED, result(follow_path::NONE, "")),
        GoalOutcome::Replaced => (
            status::ABORTED,
            result(follow_path::NONE, "replaced by a newer goal"),
        ),
        GoalOutcome::Aborted(reason, why) => {
            let code = match reason {
                AbortReason::NoProgress => follow_path::FAILED_TO_MAKE_PROGRESS,
                AbortReason::RecoveryFailed => follow_path::NO_VALID_CONTROL,
                AbortReason::OdometryJump | AbortReason::NodeStopped => follow_path::UNKNOWN,
            };
            (status::ABORTED, result(code, why))
        }
    }
}

impl<Id: Copy + PartialEq, W> Goals<Id, W> {
    /// The executing goal, if any, and its ticket.
    pub fn executing(&self) -> Option<(Id, GoalTicket)> {
        self.executing.as_ref().map(|g| (g.id, g.ticket))
    }

    /// `true` once since the statuses last changed.
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }

    fn push_ended(&mut self, ended: Ended<Id>) -> Vec<Reply<W>> {
        let id = ended.id;
        let mut replies = Vec::new();
        let mut i = 0;
        while i < self.waiting.len() {
            if self.waiting[i].0 == id {
                let (_, w) = self.waiting.swap_remove(i);
                replies.push((w, ended.status, ended.result.clone()));
            } else {
                i += 1;
            }
        }
        if self.ended.len() >= MAX_ENDED_GOALS {
            self.ended.pop_front();
        }
        self.ended.push_back(ended);
        self.changed = true;
        replies
    }

    /// Goal `id` was accepted at `now` and the controller drives to it as `ticket`. An
    /// executing goal still here (its end not yet reported) ends as replaced.
    pub fn accepted(&mut self, id: Id, ticket: GoalTicket, now: f64) -> Vec<Reply<W>> {
        let mut replies = Vec::new();
        if let Some(old) = self.executing.take() {
            let (status, result) = result_of(&GoalOutcome::Replaced);
            replies = self.push_ended(Ended {
                id: old.id,
                accepted: old.accepted,
                status,
                result,
            });
        }
        self.executing = Some(Executing {
            id,
            ticket,
            accepted: now,
        });
        self.changed = true;
        replies
    }

    /// Goal `id` was accepted at `now` and ended at once, aborted with `code` and `msg` (a
    /// path the controller refused, as Nav2 reports one).
    pub fn refused(&mut self, id: Id, now: f64, code: u16, msg: String) -> Vec<Reply<W>> {
        self.push_ended(Ended {
            id,
            accepted: now,
            status: status::ABORTED,
            result: FollowPathResult {
                error_code: code,
                error_msg: msg,
                ..FollowPathResult::default()
            },
        })
    }

    /// The controller's goal `ticket` ended as `outcome`: the replies due to the result
    /// requests that waited for it.
    pub fn on_outcome(&mut self, ticket: GoalTicket, outcome: &GoalOutcome) -> Vec<Reply<W>> {
        match &self.executing {
            Some(g) if g.ticket == ticket => {}
            _ => return Vec::new(),
        }
        let Some(g) = self.executing.take() else {
            return Vec::new();
        };
        let (status, result) = result_of(outcome);
        self.push_ended(Ended {
            id: g.id,
            accepted: g.accepted,
            status,
            result,
        })
    }

    /// A cancel of goal `id` (`None`: every goal).
    pub fn cancel(&mut self, id: Option<Id>) -> Cancel<Id> {
        let none = |code| Cancel {
            code,
            canceling: Vec::new(),
            ticket: None,
        };
        match (&self.executing, id) {
            (Some(g), None) => Cancel {
                code: cancel_code::NONE,
                canceling: vec![(g.id, g.accepted)],
                ticket: Some(g.ticket),
            },
            (Some(g), Some(id)) if g.id == id => Cancel {
                code: cancel_code::NONE,
                canceling: vec![(g.id, g.accepted)],
                ticket: Some(g.ticket),
            },
            (_, None) => none(cancel_code::REJECTED),
            (_, Some(id)) if self.ended.iter().any(|e| e.id == id) => {
                none(cancel_code::GOAL_TERMINATED)
            }
            _ => none(cancel_code::UNKNOWN_GOAL_ID),
        }
    }

    /// A result request for goal `id` by `w`: the reply now when the goal has ended or is
    /// unknown, else `None` while it waits for the goal to end.
    pub fn result_request(&mut self, id: Id, w: W) -> Option<Reply<W>> {
        if let Some(e) = self.ended.iter().rev().find(|e| e.id == id) {
            return Some((w, e.status, e.result.clone()));
        }
        match &self.executing {
            Some(g) if g.id == id && self.waiting.len() < MAX_WAITING => {
                self.waiting.push((id, w));
                None
            }
            Some(g) if g.id == id => Some((w, status::EXECUTING, FollowPathResult::default())),
            _ => Some((w, status::UNKNOWN, FollowPathResult::default())),
        }
    }

    /// Every goal known, with when it was accepted and its status: the executing one, then
    /// the ended ones, oldest first.
    pub fn statuses(&self) -> Vec<(Id, f64, i8)> {
        self.executing
            .iter()
            .map(|g| (g.id, g.accepted, status::EXECUTING))
            .chain(self.ended.iter().map(|e| (e.id, e.accepted, e.status)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_goal_aborts_the_executing_one_and_answers_its_waiting_request() {
        let mut goals: Goals<u32, &str> = Goals::default();
        goals.accepted(1, GoalTicket(1), 1.0);
        assert!(goals.result_request(1, "a").is_none());
        let replies = goals.accepted(2, GoalTicket(2), 2.0);
        assert_eq!(replies.len(), 1);
        assert_eq!((replies[0].0, replies[0].1), ("a", status::ABORTED));
        // The controller's late report of the replaced goal changes nothing.
        assert!(
            goals
                .on_outcome(GoalTicket(1), &GoalOutcome::Replaced)
                .is_empty()
        );
        assert_eq!(goals.executing(), Some((2, GoalTicket(2))));
        assert_eq!(
            goals.statuses(),
            vec![(2, 2.0, status::EXECUTING), (1, 1.0, status::ABORTED)]
        );
    }

    #[test]
    fn cancels_name_the_goal_or_say_why_not() {
        let mut goals: Goals<u32, ()> = Goals::default();
        assert_eq!(goals.cancel(None).code, cancel_code::REJECTED);
        assert_eq!(goals.cancel(Some(9)).code, cancel_code::UNKNOWN_GOAL_ID);
        goals.accepted(3, GoalTicket(5), 1.5);
        let c = goals.cancel(Some(3));
        assert_eq!((c.code, c.ticket), (cancel_code::NONE, Some(GoalTicket(5))));
        assert_eq!(c.canceling, vec![(3, 1.5)]);
        assert_eq!(goals.cancel(Some(4)).code, cancel_code::UNKNOWN_GOAL_ID);
        goals.on_outcome(GoalTicket(5), &GoalOutcome::Canceled);
        assert_eq!(goals.cancel(Some(3)).code, cancel_code::GOAL_TERMINATED);
        let r = goals.result_request(3, ()).unwrap();
        assert_eq!(r.1, status::CANCELED);
    }

    #[test]
    fn aborts_carry_nav2s_codes_and_refused_paths_end_at_once() {
        let (s, r) = result_of(&GoalOutcome::Aborted(
            AbortReason::NoProgress,
            "no progress".into(),
        ));
        assert_eq!((s, r.error_code), (status::ABORTED, 105));
        assert_eq!(r.error_msg, "no progress");
        let (_, r) = result_of(&GoalOutcome::Aborted(
            AbortReason::RecoveryFailed,
            "x".into(),
        ));
        assert_eq!(r.error_code, follow_path::NO_VALID_CONTROL);
        let mut goals: Goals<u32, ()> = Goals::default();
        goals.refused(8, 1.0, follow_path::INVALID_PATH, "no pose".into());
        let r = goals.result_request(8, ()).unwrap();
        assert_eq!((r.1, r.2.error_code), (status::ABORTED, 103));
        assert!(goals.executing().is_none());
        assert_eq!(goals.result_request(99, ()).unwrap().1, status::UNKNOWN);
    }

    #[test]
    fn ended_goals_and_waiting_requests_are_bounded() {
        let mut goals: Goals<u32, u32> = Goals::default();
        for i in 0..100u32 {
            goals.refused(i, 0.0, 0, String::new());
        }
        assert_eq!(goals.statuses().len(), MAX_ENDED_GOALS);
        goals.accepted(500, GoalTicket(1), 0.0);
        for w in 0..MAX_WAITING as u32 {
            assert!(goals.result_request(500, w).is_none());
        }
        let r = goals.result_request(500, 999).unwrap();
        assert_eq!(r.1, status::EXECUTING);
        let replies = goals.on_outcome(GoalTicket(1), &GoalOutcome::Reached);
        assert_eq!(replies.len(), MAX_WAITING);
    }
}
