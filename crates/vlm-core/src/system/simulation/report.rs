//! What a run reports: the metrics of the loop responses, the recorder's samples, the
//! energy summary and the run summary.

use super::{
    CH_STATES, Channel, Const, DimMin, EnergySummary, Engine, MAX_THRUSTERS, Observer, PlungerMode,
    RunSummary, STANDARD_GRAVITY_M_S2, State, TANK_LIQUID, ThrusterEnergy, model, quaternion,
};

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    pub(super) fn update_metrics(&mut self, t: f64, thrust: &[f64; MAX_THRUSTERS]) {
        for &i in &self.open_valve_steps {
            let s = &mut self.valve_steps[i];
            let f = thrust[s.channel];
            let step = s.to_n - s.from_n;
            if s.rise_time_s.is_none() && (f - s.to_n).abs() <= 0.1 * step.abs() {
                s.rise_time_s = Some(t - s.at_s);
            }
            s.overshoot = s.overshoot.max((f - s.to_n) * step.signum() / step.abs());
        }
        if let Some(a) = &self.active_attitude {
            let q = self.model.quaternion(&self.y);
            let qe = quaternion::error(&q, &a.target);
            let (axis, angle) = quaternion::to_axis_angle(&qe);
            let r = &mut self.attitude_responses[a.index];
            r.final_error_deg = angle.to_degrees();
            if a.initial_rad > 0.0 {
                let t_rel = t - r.at_s;
                if r.response_time_s.is_none() && angle <= 0.1 * a.initial_rad {
                    r.response_time_s = Some(t_rel);
                }
                if angle > 0.02 * a.initial_rad {
                    r.settling_time_s = None;
                } else if r.settling_time_s.is_none() {
                    r.settling_time_s = Some(t_rel);
                }
                // Past the target: the remaining rotation points against the initial one.
                let along = axis.dot(&a.axis) * angle;
                r.overshoot = r.overshoot.max(-along / a.initial_rad);
            }
        }
    }

    pub(super) fn record(&mut self, observer: &mut dyn Observer, t: f64) {
        let voltages = self.voltages_at_start();
        self.fill_sample(t, &voltages);
        observer.sample(&self.sample);
    }

    /// The channels' plunger modes, as the model's evaluation takes them.
    pub(super) fn modes(&self) -> [PlungerMode; MAX_THRUSTERS] {
        let mut modes = [PlungerMode::Seated; MAX_THRUSTERS];
        for (m, run) in modes.iter_mut().zip(&self.channels) {
            *m = run.mode;
        }
        modes
    }

    pub(super) fn voltages_at_start(&self) -> [f64; MAX_THRUSTERS] {
        let mut v = [0.0; MAX_THRUSTERS];
        for (c, chan) in self.model.channels().iter().enumerate() {
            // An open coil takes no voltage (and its current reference stays at 0 exactly).
            if self.channels[c].duty > 0.0 && !chan.faults.coil_open {
                v[c] = chan.valve.params().supply_voltage_v;
            }
        }
        v
    }

    pub(super) fn fill_sample(&mut self, t: f64, voltages: &[f64; MAX_THRUSTERS]) {
        self.sample = self.sample_at(t, voltages);
    }

    /// The sample at time `t` of the state now with the coil `voltages`, from the last
    /// sample's fields that the state does not give.
    pub(super) fn sample_at(&self, t: f64, voltages: &[f64; MAX_THRUSTERS]) -> crate::system::Sample {
        let mut d = State::zeros();
        let mut sample = self.sample;
        let feeds = self.tank_dry_at_s.is_none_or(|t_dry| t < t_dry);
        let modes = self.modes();
        self.model.evaluate(&self.y, voltages, Some(&modes), feeds, &mut d, Some(&mut sample));
        sample.time_s = t;
        sample.time_ns = Self::time_ns(t);
        for c in 0..self.n {
            sample.channel_samples[c].thruster.thrust_command_n = self.channels[c].thrust_ref_n;
            sample.channel_samples[c].valve.duty = self.channels[c].duty;
        }
        let target = self.attitude_target.unwrap_or_else(quaternion::identity);
        let e = quaternion::to_euler_zyx(&target);
        sample.attitude.target_quaternion = [target[0], target[1], target[2], target[3]];
        sample.attitude.target_euler_deg =
            [e.roll_rad.to_degrees(), e.pitch_rad.to_degrees(), e.yaw_rad.to_degrees()];
        sample.attitude.error_deg =
            quaternion::angle_between(&self.model.quaternion(&self.y), &target).to_degrees();
        sample.attitude.torque_command_n_m =
            [self.torque_cmd_n_m[0], self.torque_cmd_n_m[1], self.torque_cmd_n_m[2]];
        sample.attitude.unmet_torque_n_m =
            [self.unmet_torque_n_m[0], self.unmet_torque_n_m[1], self.unmet_torque_n_m[2]];
        sample
    }

    pub(super) fn time_ns(t: f64) -> u64 {
        // Exact at period boundaries: k * 1e9 / f rounded.
        (t * 1e9).round() as u64
    }

    /// Power and energy so far (with energy accounting, in partitioned stepping).
    pub(super) fn energy_summary(&self, t_s: f64, impulse_n_s: f64) -> Option<EnergySummary> {
        if C <= CH_STATES || self.coupled.is_some() {
            return None;
        }
        let t0_k = self.scenario.initial.chip_temperature_k;
        let mut thrusters = Vec::with_capacity(self.n);
        let mut worst: f64 = 0.0;
        for (c, chan) in self.model.channels().iter().enumerate() {
            let [heater, coil, loss, prop] = self.channels[c].energy_j;
            let capacity_j_k = heat_capacity_j_k(chan);
            let t_k = self.y[model::channel_index(c, model::channel::CHIP_TEMPERATURE)];
            let stored = capacity_j_k * (t_k - t0_k);
            let scale = heater.abs().max(loss.abs()).max(stored.abs()).max(f64::MIN_POSITIVE);
            worst = worst.max((heater - stored - loss - prop).abs() / scale);
            let per_s = |e: f64| if t_s > 0.0 { e / t_s } else { 0.0 };
            thrusters.push(ThrusterEnergy {
                heater_energy_j: heater,
                coil_energy_j: coil,
                loss_energy_j: loss,
                propellant_heat_j: prop,
                stored_heat_j: stored,
                mean_heater_power_w: per_s(heater),
                mean_coil_power_w: per_s(coil),
            });
        }
        let electrical: f64 = thrusters.iter().map(|e| e.heater_energy_j + e.coil_energy_j).sum();
        Some(EnergySummary {
            thrusters,
            electrical_energy_j: electrical,
            mean_electrical_power_w: if t_s > 0.0 { electrical / t_s } else { 0.0 },
            peak_electrical_power_w: self.peak_electrical_power_w,
            energy_per_impulse_j_n_s: if impulse_n_s > 0.0 { electrical / impulse_n_s } else { f64::NAN },
            balance_relative_error: worst,
        })
    }

    /// The summary of the run so far.
    pub fn summary(&self, wall_time_s: f64) -> RunSummary {
        let y = &self.y;
        let impulse = self.model.total_impulse_n_s(y);
        let expelled = self.model.total_expelled_kg(y);
        let stats = self.stats();
        let t = self.time_s();
        let max_opt = |it: &mut dyn Iterator<Item = Option<f64>>| {
            it.fold(0.0_f64, |m, v| match v {
                Some(v) => m.max(v),
                None => f64::NAN,
            })
        };
        RunSummary {
            name: self.scenario.name.clone(),
            simulated_time_s: t,
            total_impulse_n_s: impulse,
            propellant_expelled_kg: expelled,
            propellant_used_kg: self.scenario.tank.initial_propellant_kg - y[TANK_LIQUID],
            mean_specific_impulse_s: if expelled > 0.0 {
                impulse / (expelled * STANDARD_GRAVITY_M_S2)
            } else {
                0.0
            },
            max_total_thrust_n: self.max_total_thrust_n,
            final_tank_pressure_pa: self.model.tank.pressure_pa(y[TANK_LIQUID].max(0.0)),
            final_tank_propellant_kg: y[TANK_LIQUID],
            tank_empty_at_s: self.tank_dry_at_s.unwrap_or(f64::NAN),
            mass_balance_relative_error: (self.model.propellant_total_kg(y) - self.initial_propellant_kg)
                .abs()
                / self.initial_propellant_kg,
            valve_rise_time_max_s: max_opt(&mut self.valve_steps.iter().map(|s| s.rise_time_s)),
            valve_overshoot_max: self.valve_steps.iter().map(|s| s.overshoot).fold(0.0, f64::max),
            valve_steps: self.valve_steps.clone(),
            attitude_response_time_max_s: max_opt(
                &mut self.attitude_responses.iter().map(|r| r.response_time_s),
            ),
            attitude_settling_time_max_s: max_opt(
                &mut self.attitude_responses.iter().map(|r| r.settling_time_s),
            ),
            attitude_overshoot_max: self.attitude_responses.iter().map(|r| r.overshoot).fold(0.0, f64::max),
            attitude_final_error_max_deg: if self.attitude_responses.is_empty() {
                f64::NAN
            } else {
                self.attitude_responses.iter().map(|r| r.final_error_deg).fold(0.0, f64::max)
            },
            attitude_responses: self.attitude_responses.clone(),
            steps: stats.accepted_steps,
            rejected_steps: stats.rejected_steps,
            rhs_evaluations: stats.rhs_evaluations,
            jacobian_evaluations: stats.jacobian_evaluations,
            events_located: self.events_located,
            pwm_periods: self.period_index,
            wall_time_s,
            real_time_factor: if wall_time_s > 0.0 { t / wall_time_s } else { f64::INFINITY },
            energy: self.energy_summary(t, impulse),
            fast: self.fast_summary(impulse),
        }
    }
}

/// The plunger mode of a channel at state `y` and time `t` ([`Valve::classify`]).
/// The chip's heat capacity: the energy balance's, or `1 / K` of eq. (23).
pub(super) fn heat_capacity_j_k(chan: &Channel) -> f64 {
    chan.energy
        .as_ref()
        .map_or_else(|| 1.0 / chan.thruster.params().heater.gain_k_w_s, |e| e.heat_capacity_j_k)
}
