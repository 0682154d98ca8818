//! Helpers shared by the exercise tests: a quick request, grading with a collecting reporter,
//! and the failed checks of a run of events.

#![allow(dead_code)]

use std::sync::{Arc, Mutex};

use spinup::grade::events::{Event, Outcome, Reporter};
use spinup::grade::report::Request;

pub fn quick(seed: u64) -> Request {
    Request {
        seed,
        quick: true,
        ..Default::default()
    }
}

/// Grade with a collecting reporter; returns the outcome and the events.
pub fn graded(f: impl FnOnce(&Reporter) -> Outcome) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    let (r, events) = Reporter::collecting();
    let out = f(&r);
    (out, events)
}

pub fn failed_checks(events: &Arc<Mutex<Vec<Event>>>) -> Vec<String> {
    events
        .lock()
        .unwrap()
        .iter()
        .filter_map(|e| match e {
            Event::Check {
                passed: false,
                name,
                message,
            } => Some(format!("{name}: {message}")),
            _ => None,
        })
        .collect()
}
