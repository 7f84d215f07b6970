//! Commands taking effect at their PWM period: duty, on-time, thrust, torque and attitude
//! commands, heater drives, faults and their isolation, and the allocation of a torque.

use super::{
    ActiveAttitude, AttitudeResponse, Command, Const, DimMin, Engine, EulerZyx, Fault, HeaterDrive,
    MAX_THRUSTERS, Observer, PlungerHold, STEP_MEMORY_SLOTS, ThrustPi, Thruster, ValveDrive, ValveStep,
    Vector3, model, quaternion,
};
use crate::control::HeaterPi;

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    pub(super) fn apply_commands(&mut self, t: f64, observer: &mut dyn Observer) {
        let tol = 1e-9 / self.f_pwm_hz;
        while let Some(cmd) = self.scenario.commands.get(self.next_command) {
            if cmd.at_s() > t + tol {
                break;
            }
            let index = self.next_command;
            self.next_command += 1;
            // A clone (at command times only, not in the periods between).
            match &self.scenario.commands[index].clone() {
                Command::Duty { duty, .. } => {
                    let mut d = [0.0; MAX_THRUSTERS];
                    d[..duty.len()].copy_from_slice(duty);
                    self.open_loop(ValveDrive::Duty(d));
                    observer.event(t, &format!("open-loop duty {duty:?}"));
                }
                Command::OnTime { on_time_s, .. } => {
                    let mut left = [0.0; MAX_THRUSTERS];
                    left[..on_time_s.len()].copy_from_slice(on_time_s);
                    self.open_loop(ValveDrive::OnTime(left));
                    observer.event(t, &format!("open-loop on-time {on_time_s:?} s"));
                }
                &Command::Torque { torque_n_m, .. } => {
                    self.drive = ValveDrive::Closed;
                    self.attitude_target = None;
                    self.finish_attitude();
                    self.open_valve_steps.clear();
                    self.torque_demand = Some(Vector3::from(torque_n_m));
                    observer.event(t, &format!("torque demand {torque_n_m:?} N m"));
                }
                &Command::Heater { thruster, drive, .. } => {
                    let drive = self.set_heater(thruster, drive);
                    let text = serde_json::to_string(&drive).unwrap_or_default();
                    observer.event(t, &format!("heater: thruster {thruster}: {text}"));
                }
                &Command::Fault { thruster, fault, isolated, .. } => {
                    self.apply_fault(thruster, fault);
                    let note = if isolated {
                        self.isolate(thruster);
                        ", isolated: the allocation no longer uses it"
                    } else {
                        ""
                    };
                    observer.event(t, &format!("fault: thruster {thruster}: {}{note}", fault.describe()));
                }
                Command::Thrust { thrust_n, .. } => {
                    self.thrust_command(t, thrust_n);
                    observer.event(t, &format!("thrust command {thrust_n:?} N"));
                }
                &Command::Attitude { roll_deg, pitch_deg, yaw_deg, .. } => {
                    self.attitude_command(t, roll_deg, pitch_deg, yaw_deg);
                    observer.event(
                        t,
                        &format!(
                            "attitude command roll {roll_deg} deg, pitch {pitch_deg} deg, yaw {yaw_deg} deg"
                        ),
                    );
                }
            }
        }
    }

    /// A thrust command's references: the attitude law, a torque demand and open loop end;
    /// a step of a reference starts its rise-time metric.
    fn thrust_command(&mut self, t: f64, thrust_n: &[f64]) {
        self.drive = ValveDrive::Closed;
        self.torque_demand = None;
        self.attitude_target = None;
        self.finish_attitude();
        self.torque_cmd_n_m = Vector3::zeros();
        self.unmet_torque_n_m = Vector3::zeros();
        self.open_valve_steps.clear();
        for (c, f) in thrust_n.iter().enumerate() {
            if (*f - self.channels[c].thrust_ref_n).abs() > 0.0 {
                self.open_valve_steps.push(self.valve_steps.len());
                self.valve_steps.push(ValveStep {
                    at_s: t,
                    channel: c,
                    from_n: self.channels[c].thrust_ref_n,
                    to_n: *f,
                    rise_time_s: None,
                    overshoot: 0.0,
                });
            }
        }
        for (run, &f) in self.channels.iter_mut().zip(thrust_n) {
            run.thrust_ref_n = f;
        }
    }

    /// An attitude command: the PD law (37) and the allocation set the references from now
    /// on; its response metric starts.
    fn attitude_command(&mut self, t: f64, roll_deg: f64, pitch_deg: f64, yaw_deg: f64) {
        self.drive = ValveDrive::Closed;
        self.torque_demand = None;
        self.open_valve_steps.clear();
        self.finish_attitude();
        let target = EulerZyx {
            roll_rad: roll_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            yaw_rad: yaw_deg.to_radians(),
        }
        .to_quaternion();
        let q = self.model.quaternion(&self.y);
        let (axis, angle) = quaternion::to_axis_angle(&quaternion::error(&q, &target));
        self.attitude_target = Some(target);
        self.active_attitude =
            Some(ActiveAttitude { index: self.attitude_responses.len(), target, axis, initial_rad: angle });
        self.attitude_responses.push(AttitudeResponse {
            at_s: t,
            initial_error_deg: angle.to_degrees(),
            response_time_s: None,
            settling_time_s: None,
            overshoot: 0.0,
            final_error_deg: angle.to_degrees(),
        });
    }

    pub(super) fn finish_attitude(&mut self) {
        self.active_attitude = None;
    }

    /// Puts the valves in open loop (`drive`): the attitude law, a torque demand and the
    /// thrust references are off, and the PI loops start afresh when the loop closes again.
    fn open_loop(&mut self, drive: ValveDrive) {
        self.attitude_target = None;
        self.torque_demand = None;
        self.finish_attitude();
        self.open_valve_steps.clear();
        self.torque_cmd_n_m = Vector3::zeros();
        self.unmet_torque_n_m = Vector3::zeros();
        self.drive = drive;
        for run in &mut self.channels {
            run.thrust_ref_n = 0.0;
            run.pi = ThrustPi::new(self.scenario.valve_control);
        }
    }

    /// Sets thruster `c`'s heater drive from now on (`None`: its drive of the scenario) and
    /// returns it: the model's channel and the controllers' (nominal) one, a fresh heater PI
    /// state, and the channel's integrator, step memory, sharing class and fast-stepping fit
    /// told that its right-hand side changed.
    fn set_heater(&mut self, c: usize, drive: Option<HeaterDrive>) -> HeaterDrive {
        let drive = drive.unwrap_or_else(|| {
            self.scenario.resolved_thrusters().map_or(self.scenario.heater_drive, |r| r[c].heater_drive)
        });
        self.nominal[c].heater = drive;
        self.model.channel_mut(c).heater = drive;
        self.channels[c].heater_pi = HeaterPi::default();
        self.channels[c].stepper.discontinuity();
        self.channels[c].step_memory = [None; STEP_MEMORY_SLOTS];
        self.set_parameter_classes();
        if let Some(f) = self.fast.as_mut() {
            f.forget(c);
        }
        drive
    }

    /// Puts `fault` on channel `c` from now on ([`crate::faults`]): the model's channel
    /// changes, the controllers' (nominal) model does not. A stuck plunger is held where it
    /// is (stuck closed: moved onto the seat; stuck open: moved to its opening), an open
    /// coil drops its current to zero.
    pub(super) fn apply_fault(&mut self, c: usize, fault: Fault) {
        let pos = model::channel_index(c, model::channel::POSITION);
        let cur = model::channel_index(c, model::channel::CURRENT);
        let chan = self.model.channel_mut(c);
        chan.faults.active = true;
        match fault {
            Fault::ValveStuckClosed => {
                chan.faults.plunger = PlungerHold::Stuck;
                self.y[pos] = 0.0;
            }
            Fault::ValveStuckOpen { position_m } => {
                chan.faults.plunger = PlungerHold::Stuck;
                self.y[pos] = position_m.clamp(0.0, chan.valve.params().stroke_m);
            }
            Fault::CoilOpenCircuit => {
                chan.faults.coil_open = true;
                self.y[cur] = 0.0;
            }
            Fault::HeaterFailed => chan.faults.heater_failed = true,
            Fault::ThroatBlocked { area_factor } => {
                let mut p = chan.thruster.params().clone();
                p.throat_area_m2 *= area_factor;
                chan.thruster = Thruster::new_unchecked(p);
            }
            Fault::SeatLeak { gap_m } => chan.faults.leak_gap_m = gap_m,
        }
        self.channels[c].stepper.discontinuity();
        self.channels[c].step_memory = [None; STEP_MEMORY_SLOTS];
        self.set_parameter_classes();
        if let Some(f) = self.fast.as_mut() {
            f.forget(c);
        }
    }

    /// Takes thruster `c` out of the allocation (fault detection and isolation): its limit
    /// becomes 0, and the allocator is rebuilt by least squares (the closed form needs all
    /// thrusters the paper's layout has). At command time only, not in the periods between.
    pub(super) fn isolate(&mut self, c: usize) {
        self.channels[c].isolated = true;
        let mut isolated = [false; MAX_THRUSTERS];
        for (i, run) in isolated.iter_mut().zip(&self.channels) {
            *i = run.isolated;
        }
        // Valid columns and limits (checked with the scenario): least squares takes any.
        if let Ok(a) = crate::system::checked::allocator(&self.scenario, &isolated[..self.n]) {
            self.allocator = a;
        }
    }

    /// The thrust references for the commanded torque, and the torque left unmet.
    pub(super) fn allocate(&mut self) {
        let n = self.n;
        let mut thrust_n = [0.0; MAX_THRUSTERS];
        for (f, run) in thrust_n.iter_mut().zip(&self.channels) {
            *f = run.thrust_ref_n;
        }
        let outcome = self.allocator.allocate(&self.torque_cmd_n_m, &mut thrust_n[..n]);
        for (run, &f) in self.channels.iter_mut().zip(&thrust_n) {
            run.thrust_ref_n = f;
        }
        self.unmet_torque_n_m = outcome.unmet_torque_n_m;
    }
}
