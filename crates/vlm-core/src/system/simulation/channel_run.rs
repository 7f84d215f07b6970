//! One thruster channel at run time: what the run loop keeps per channel besides the
//! physical model's [`Channel`](crate::system::channel::Channel) and its part of the flat
//! state. The engine holds one per channel in storage allocated when the run is set up
//! ([`super::Engine::channels`]); the stepping code takes `&mut` of it.

use super::{PlungerMode, STEP_MEMORY_SLOTS, Stepper};
use crate::control::{HeaterPi, ThrustPi};

/// One channel's controllers, command state, integrator and energy accounts.
#[derive(Clone)]
pub(super) struct ChannelRun<const C: usize> {
    /// The valve's thrust loop (38), sampled at each period start.
    pub pi: ThrustPi,
    /// The sampled heater controller (`heater_drive.mode = "pi"`).
    pub heater_pi: HeaterPi,
    /// The thrust reference, N (a thrust command, or the allocation's share of a torque).
    pub thrust_ref_n: f64,
    /// The duty of the current period.
    pub duty: f64,
    /// Taken out of the allocation by an isolated fault.
    pub isolated: bool,
    /// The first channel with equal parameters ([`super::sharing`]).
    pub parameter_class: usize,
    /// The first channel whose controllers' model (the nominal channel) is equal: the one
    /// whose feed-forward this channel takes under the same reference ([`super::sharing`]).
    pub nominal_class: usize,
    /// The channel's integrator (partitioned stepping).
    pub stepper: Stepper<C>,
    /// The first step size that succeeded after each kind of segment start the last time it
    /// occurred ([`super::SegmentStart`], [`super::event_slot`]): the PWM loop repeats
    /// itself, so last period's step after (say) the falling edge is the best first guess
    /// for this period's.
    pub step_memory: [Option<f64>; STEP_MEMORY_SLOTS],
    /// The plunger's mode (the valve's hybrid state).
    pub mode: PlungerMode,
    /// With energy accounting (`C` = [`super::CH_STATES_ENERGY`]): the heater, coil, loss and
    /// propellant energies so far, J (the last four components of its vector).
    pub energy_j: [f64; 4],
}

impl<const C: usize> ChannelRun<C> {
    /// A channel at t = 0: valve shut and seated, no reference, fresh integrator.
    pub fn new(pi: ThrustPi, stepper: Stepper<C>) -> Self {
        Self {
            pi,
            heater_pi: HeaterPi::default(),
            thrust_ref_n: 0.0,
            duty: 0.0,
            isolated: false,
            parameter_class: 0,
            nominal_class: 0,
            stepper,
            step_memory: [None; STEP_MEMORY_SLOTS],
            mode: PlungerMode::Seated,
            energy_j: [0.0; 4],
        }
    }

    /// Sets back what the integration of a period changes (integrator, step memory, mode,
    /// energies) to `from`'s: the period is run again when the tank runs dry inside it.
    pub fn restore_period(&mut self, from: &Self) {
        self.stepper.clone_from(&from.stepper);
        self.step_memory = from.step_memory;
        self.mode = from.mode;
        self.energy_j = from.energy_j;
    }
}
