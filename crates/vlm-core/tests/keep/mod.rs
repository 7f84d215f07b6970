//! An observer that keeps every sample and event of a run, for the tests that compare runs.

use vlm_core::system::Sample;
use vlm_core::system::simulation::Observer;

/// Keeps every sample and event.
#[derive(Default)]
pub struct Keep {
    /// The samples, in order.
    pub samples: Vec<Sample>,
    /// The events, `(time_s, message)`.
    pub events: Vec<(f64, String)>,
}

impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.samples.push(*s);
    }
    fn event(&mut self, t: f64, m: &str) {
        self.events.push((t, m.to_owned()));
    }
}
