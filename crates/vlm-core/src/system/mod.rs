//! The assembled system: one shared tank, 1 to 16 valve + thruster channels, the rigid body,
//! and the sampled controllers that drive them.
//!
//! - [`model`]: the flat state layout, the typed views of it, and the right-hand side.
//! - [`channel`]: one valve + thruster channel on its own (for outside tools).
//! - [`checked`]: a scenario checked for a run, once ([`CheckedScenario`], which
//!   [`Simulation::new`] takes), the allocator of its layout and the warnings that need the
//!   models.
//! - [`simulation`]: the event-driven run loop (PWM edges and controller samples are
//!   interval ends, never inside a step) and the recorder interface.
//! - [`period_map`]: one channel over one PWM period, for linearisation.
//! - [`sample`]: what a run records at one instant, in parts, each field documented once.
//! - `stepping`: one channel's integrator behind one interface, and event location.
//! - [`summary`]: the run summary and the loop-response metrics.

mod body;
pub mod channel;
pub mod checked;
mod coupled;
pub mod model;
pub mod period_map;
pub mod sample;
pub mod simulation;
mod stepping;
pub mod summary;

pub use channel::{CHANNEL_STATE_NAMES, CHANNEL_STATES, Channel, ChannelOutputs};
pub use checked::CheckedScenario;
pub use model::{Layout, MAX_STATES, MAX_THRUSTERS, Model, Mounting, State};
pub use sample::{
    AttitudeSample, ChannelSample, FieldDoc, Sample, SamplePart, TankSample, ThrusterSample, TotalsSample,
    ValveSample,
};
pub use simulation::{Observer, RunSummary, Simulation, SimulationError};
