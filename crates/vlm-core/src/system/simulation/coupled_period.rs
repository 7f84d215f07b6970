//! The period on one integrator of the whole state (`integrator.coupling = "coupled"`),
//! the reference partitioned stepping is measured against.

use super::{
    Const, DimMin, Engine, Held, MAX_THRUSTERS, Model, Observer, SimulationError, TANK_LIQUID, model,
};

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    /// The period on one integrator of the whole state (`integrator.coupling = "coupled"`):
    /// segments end at every channel's falling edge and where the tank runs dry.
    pub(super) fn integrate_period_coupled(
        &mut self,
        t0: f64,
        t1: f64,
        edges: &[(f64, usize)],
        mut voltage: [f64; MAX_THRUSTERS],
        dry_at_s: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimulationError> {
        let m_tank0 = self.y[TANK_LIQUID];
        let feeds_until = if m_tank0 > 0.0 { dry_at_s } else { f64::NEG_INFINITY };
        let n = self.n;
        let lay = self.model.layout();
        let mut ta = t0;
        let mut next = 0;
        loop {
            let mut tb = edges.get(next).map_or(t1, |e| e.0.min(t1));
            if ta < feeds_until && feeds_until < tb {
                tb = feeds_until;
            }
            if tb > ta {
                let sys = Held {
                    model: &self.model,
                    voltage_v: voltage,
                    modes: None,
                    tank_feeds: ta < feeds_until,
                };
                let Some(stepper) = self.coupled.as_mut() else { unreachable!("coupled mode") };
                stepper
                    .advance(&sys, ta, tb, &mut self.y)
                    .map_err(|e| SimulationError::from_integration(&e, |i| lay.state_name(i)))?;
                for (c, chan) in self.model.channels().iter().enumerate() {
                    let i = model::channel_index(c, model::channel::POSITION);
                    self.y[i] = self.y[i].clamp(0.0, chan.valve.params().stroke_m);
                }
                ta = tb;
            }
            if ta >= t1 {
                break;
            }
            let mut switched = false;
            while next < n && edges[next].0 <= ta {
                voltage[edges[next].1] = 0.0;
                next += 1;
                switched = true;
            }
            if switched && self.scenario.recorder.pwm_edges {
                self.fill_sample(ta, &voltage);
                observer.sample(&self.sample);
            }
        }
        let p_tank = self.model.tank_pressure_pa(&self.y);
        for (c, v) in voltage.iter().enumerate().take(n) {
            let chan = self.model.channel(c);
            let chamber = Model::chamber(&self.y, c);
            let inputs = crate::valve::ValveInputs {
                voltage_v: *v,
                inlet_pressure_pa: p_tank,
                outlet_pressure_pa: chan.thruster.pressure_pa(&chamber),
            };
            let vs = crate::valve::ValveState {
                position_m: self.y[model::channel_index(c, model::channel::POSITION)],
                current_a: self.y[model::channel_index(c, model::channel::CURRENT)],
            };
            self.channels[c].mode = chan.valve.classify(&vs, &inputs);
        }
        self.tank_draw_rate_kg_s = (m_tank0 - self.y[TANK_LIQUID]) / (t1 - t0);
        self.check_finite(t1)
    }
}
