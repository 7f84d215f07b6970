//! Channels that repeat another channel's PWM period bit for bit.
//!
//! Partitioned stepping integrates each channel over a period from its own start vector,
//! duty, coil voltage and integrator state, with the tank pressure shared
//! ([`super::TankOverPeriod`]). Two channels with equal parameters (valve, thruster, heater
//! drive, faults, thermal model) that enter a period with the same start vector, duty,
//! plunger-mode history and integrator state (step proposal, controller memory, step
//! memory) go through the same floating-point operations: the later one takes the earlier
//! one's result instead of integrating it again. Symmetric layouts under symmetric commands
//! (the paper's four thrusters in its thrust phase) integrate one channel in place of four,
//! and the results are the same bits. The integrator counters count the work as if it had
//! been done (so summaries do not change); [`super::Engine::shared_channel_periods`] counts
//! what was saved. Likewise a channel whose nominal parameters (the controllers' model)
//! equal an earlier one's takes that channel's feed-forward when their thrust references
//! are the same bits (the feed-forward is a pure function of the two).

use nalgebra::{Const, DimMin, SVector};

use super::{Engine, PerChannel};
use crate::integrators::Stats;
use crate::system::model::MAX_THRUSTERS;

/// No earlier channel to copy.
pub(super) const NONE: usize = usize::MAX;

/// Equal bits (not `==`: `-0.0` and `0.0` may go different ways, and a NaN never equals).
fn same_vector<const C: usize>(a: &SVector<f64, C>, b: &SVector<f64, C>) -> bool {
    a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    /// Sets each channel's parameter class and nominal class: the first channel of equal
    /// parameters, and of equal nominal parameters (itself if none before it). When the run
    /// is set up and whenever a command (a fault, a heater drive) changes a channel.
    pub(super) fn set_parameter_classes(&mut self) {
        for c in 0..self.n {
            let class = (0..c).find(|&o| self.model.channel(o) == self.model.channel(c)).unwrap_or(c);
            self.channels[c].parameter_class = class;
            let nominal = (0..c).find(|&o| self.nominal[o] == self.nominal[c]).unwrap_or(c);
            self.channels[c].nominal_class = nominal;
        }
    }

    /// Per channel, an earlier channel whose period this one repeats ([`NONE`]: integrate
    /// it). `yc` are the start vectors.
    pub(super) fn period_sources(&self, yc: &[SVector<f64, C>; MAX_THRUSTERS]) -> PerChannel<usize> {
        let mut source = [NONE; MAX_THRUSTERS];
        for c in 1..self.n {
            let class = self.channels[c].parameter_class;
            if class == c {
                continue;
            }
            source[c] = (class..c)
                .find(|&o| {
                    let (a, b) = (&self.channels[o], &self.channels[c]);
                    source[o] == NONE
                        && a.parameter_class == class
                        && a.duty.to_bits() == b.duty.to_bits()
                        && self.model.channel(o).heater == self.model.channel(c).heater
                        && a.step_memory == b.step_memory
                        && same_vector(&yc[o], &yc[c])
                        && a.stepper.same_course(&b.stepper)
                })
                .unwrap_or(NONE);
        }
        source
    }

    /// Channel `c` takes the period of channel `s` (integrated just before, from the same
    /// start): its end vector, integrator state and plunger mode, with `work` (what the
    /// integration of `s` cost) added to its counters and `events` to the events located.
    pub(super) fn repeat_period(
        &mut self,
        c: usize,
        s: usize,
        yc: &mut [SVector<f64, C>; MAX_THRUSTERS],
        work: Stats,
        events: u64,
    ) {
        debug_assert!(s < c);
        yc[c] = yc[s];
        let (before, after) = self.channels.split_at_mut(c);
        let (from, to) = (&before[s], &mut after[0]);
        to.stepper.follow(&from.stepper, work);
        to.step_memory = from.step_memory;
        to.mode = from.mode;
        if let Some(f) = self.fast.as_mut() {
            f.forget(c);
        }
        self.events_located += events;
        self.shared_channel_periods += 1;
    }
}
