//! Thruster faults: scenario commands that break one thruster from a given time on
//! (`{"kind": "fault", "at_s": ..., "thruster": i, "fault": {"type": ...}}`). The
//! controllers are not told (there is no fault detection): the PI loop and the allocation
//! go on as if the thruster were healthy, which is what a failure study asks.
//!
//! | fault | physics (docs/model.md, faults) |
//! |---|---|
//! | `valve_stuck_closed` | plunger held on the seat: `x = 0`, `x' = 0`, no flow; the coil still carries current |
//! | `valve_stuck_open` | plunger held at `position_m`: `x' = 0`, the flow of (30)-(31), (35) at that opening for the pressures of the moment |
//! | `coil_open_circuit` | no current can flow: `i = 0` from the fault on (the flyback transient is not modelled), the spring closes the valve |
//! | `heater_failed` | heater power 0: the chip cools by (23) with `P = 0` |
//! | `throat_blocked` | throat area `A_t` times `area_factor` in (1)-(6) (the exit area keeps the area ratio of the blocked throat) |
//! | `seat_leak` | liquid passes the seat through a gap of `gap_m` while the plunger opens less than that: the valve's flow law (30)-(31), (35) at `max(x, gap)` |

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::validate::{self, ParameterError};

/// A fault of one thruster.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// The plunger sticks on the seat.
    ValveStuckClosed,
    /// The plunger sticks at an opening.
    ValveStuckOpen {
        /// Opening, m, in `[0, valve.stroke_m]`.
        position_m: f64,
    },
    /// The coil's circuit opens: no current.
    CoilOpenCircuit,
    /// The heater delivers nothing.
    HeaterFailed,
    /// Deposits block part of the throat.
    ThroatBlocked {
        /// Remaining fraction of the throat area, in (0, 1].
        area_factor: f64,
    },
    /// Liquid leaks past the closed seat.
    SeatLeak {
        /// Height of the leak gap at the seat, m, in `(0, valve.stroke_m]`.
        gap_m: f64,
    },
}

impl Fault {
    /// Checks the fault's values against the valve's stroke `stroke_m`.
    ///
    /// # Errors
    /// The offending field under `prefix`.
    pub fn validate(&self, prefix: &str, stroke_m: f64) -> Result<(), ParameterError> {
        match *self {
            Self::ValveStuckOpen { position_m } => {
                validate::in_range(prefix, "position_m", position_m, 0.0, stroke_m)
            }
            Self::ThroatBlocked { area_factor } => {
                validate::positive(prefix, "area_factor", area_factor)?;
                validate::in_range(prefix, "area_factor", area_factor, 0.0, 1.0)
            }
            Self::SeatLeak { gap_m } => {
                validate::positive(prefix, "gap_m", gap_m)?;
                validate::in_range(prefix, "gap_m", gap_m, 0.0, stroke_m)
            }
            Self::ValveStuckClosed | Self::CoilOpenCircuit | Self::HeaterFailed => Ok(()),
        }
    }

    /// A one-line description for the log.
    pub fn describe(&self) -> String {
        match *self {
            Self::ValveStuckClosed => "valve stuck closed".to_owned(),
            Self::ValveStuckOpen { position_m } => format!("valve stuck open at {position_m:e} m"),
            Self::CoilOpenCircuit => "coil open circuit".to_owned(),
            Self::HeaterFailed => "heater failed".to_owned(),
            Self::ThroatBlocked { area_factor } => format!("throat blocked to {area_factor} of its area"),
            Self::SeatLeak { gap_m } => format!("seat leak through a {gap_m:e} m gap"),
        }
    }
}

/// The plunger held by a fault.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum PlungerHold {
    /// It moves as the valve model says.
    #[default]
    Free,
    /// Held at its present position (stuck closed or open).
    Stuck,
}

/// The faults active on one channel (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelFaults {
    /// Whether any fault is active (set with the fault, [`Self::apply`]): the right-hand
    /// side of a healthy channel tests this one flag and takes the fault-free path.
    pub active: bool,
    /// Whether the plunger is stuck.
    pub plunger: PlungerHold,
    /// The coil carries no current.
    pub coil_open: bool,
    /// The heater delivers nothing.
    pub heater_failed: bool,
    /// Gap of a seat leak, m (0: none).
    pub leak_gap_m: f64,
}

impl ChannelFaults {
    /// Whether any fault is active.
    #[inline]
    pub fn any(&self) -> bool {
        self.active
    }
}
