//! What the system does at one instant: the [`Sample`] a run records, in parts (the tank,
//! each channel's thruster and valve, the attitude, the totals).
//!
//! Each part is defined once, here, by [`sample_part!`]: the struct, its field docs and
//! [`SamplePart`] (the field table and a field-by-field serialiser) come from the same
//! list, so the log's messages and schemas (vlm-cli) and Python's signals (vlm-py), which
//! serialise these types, pick up a new field without an edit of their own.

use serde::Serialize;
use serde::ser::SerializeStruct;

use super::model::MAX_THRUSTERS;

/// A field of a sample part: its name (SI unit in the name), how many numbers it holds and
/// its description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDoc {
    /// The field's name, as serialised.
    pub name: &'static str,
    /// How many numbers: 1 for a number, `N` for an array of `N`.
    pub len: usize,
    /// The doc comment's text (leading spaces of each line included; see
    /// [`Self::description`]).
    doc: &'static str,
}

impl FieldDoc {
    /// The field's description: its doc comment, on one line.
    pub fn description(&self) -> String {
        self.doc.split_whitespace().collect::<Vec<_>>().join(" ")
    }
}

/// How many numbers a field type holds.
pub trait FieldLen {
    /// 1 for a number, `N` for an array of `N`.
    const LEN: usize;
}

impl FieldLen for f64 {
    const LEN: usize = 1;
}

impl<const N: usize> FieldLen for [f64; N] {
    const LEN: usize = N;
}

/// The numbers of a field, in order.
pub trait FieldNumbers {
    /// Appends the field's numbers to `out`.
    fn push_to(&self, out: &mut Vec<f64>);
}

impl FieldNumbers for f64 {
    fn push_to(&self, out: &mut Vec<f64>) {
        out.push(*self);
    }
}

impl<const N: usize> FieldNumbers for [f64; N] {
    fn push_to(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(self);
    }
}

/// The name of component `i` of the array field `field`: quaternions `w x y z`, Euler angles
/// `roll pitch yaw`, other 3-vectors `x y z` (body axes); anything else its index. The one
/// rule by which Python's signals and the FMU's variables name a vector's components
/// (`attitude.quaternion.w`, `thruster0.force_n.x`).
pub fn component_name(field: &str, i: usize) -> String {
    const QUATERNION: [&str; 4] = ["w", "x", "y", "z"];
    const EULER: [&str; 3] = ["roll", "pitch", "yaw"];
    const AXES: [&str; 3] = ["x", "y", "z"];
    let names: &[&str] = if field.contains("quaternion") {
        &QUATERNION
    } else if field.contains("euler") {
        &EULER
    } else {
        &AXES
    };
    names.get(i).map_or_else(|| i.to_string(), |s| (*s).to_owned())
}

/// A part of a [`Sample`]: a flat struct of numbers and fixed-size arrays of numbers.
pub trait SamplePart: Serialize + Default + Copy {
    /// The fields, in serialisation order.
    const FIELDS: &'static [FieldDoc];

    /// Appends every field's numbers to `out`, in the order of [`Self::FIELDS`] (an array
    /// field's components in order).
    fn push_numbers(&self, out: &mut Vec<f64>);

    /// Serialises every field into `st` (a struct being written by the caller, which may
    /// add fields of its own, such as a time stamp).
    ///
    /// # Errors
    ///
    /// The serialiser's.
    fn serialize_fields<S: SerializeStruct>(&self, st: &mut S) -> Result<(), S::Error>;
}

/// Defines a sample part: the struct with its documented public fields, and its
/// [`SamplePart`] table and serialiser from the same list.
macro_rules! sample_part {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident {
            $( $(#[doc = $doc:literal])+ pub $field:ident : $ty:ty, )+
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )+
        }

        impl SamplePart for $name {
            const FIELDS: &'static [FieldDoc] =
                &[$(FieldDoc {
                    name: stringify!($field),
                    len: <$ty as FieldLen>::LEN,
                    doc: concat!($($doc),+),
                }),+];

            fn serialize_fields<S: SerializeStruct>(&self, st: &mut S) -> Result<(), S::Error> {
                $( st.serialize_field(stringify!($field), &self.$field)?; )+
                Ok(())
            }

            fn push_numbers(&self, out: &mut Vec<f64>) {
                $( FieldNumbers::push_to(&self.$field, out); )+
            }
        }
    };
}

sample_part! {
    /// The tank at one instant.
    pub struct TankSample {
        /// Tank pressure (N2 blanket, isothermal, eq. (36)), Pa.
        pub pressure_pa: f64,
        /// Liquid propellant left in the tank, kg.
        pub propellant_kg: f64,
    }
}

sample_part! {
    /// One thruster (chamber, nozzle, chip and heater) at one instant.
    pub struct ThrusterSample {
        /// Thrust, eq. (1), N.
        pub thrust_n: f64,
        /// Thrust reference of the valve loop (PI, eq. (38)), N.
        pub thrust_command_n: f64,
        /// Liquid mass flow into the chamber through the valve `m1`, eq. (35), kg/s (the
        /// valve's `mass_flow_kg_s`, here too so that the chamber's mass balance reads from
        /// one part).
        pub valve_mass_flow_kg_s: f64,
        /// Vaporisation rate in the chamber `m2`, eq. (18), kg/s.
        pub vaporization_kg_s: f64,
        /// Mass flow through the nozzle `m3`, eq. (15), kg/s.
        pub nozzle_mass_flow_kg_s: f64,
        /// Instantaneous specific impulse `F / (m3 g0)`, s.
        pub specific_impulse_s: f64,
        /// Chamber pressure `p1`, Pa.
        pub chamber_pressure_pa: f64,
        /// Chamber gas temperature, K.
        pub chamber_temperature_k: f64,
        /// Chip (heater) temperature `T_n`, eq. (23), K.
        pub chip_temperature_k: f64,
        /// Heater power, W.
        pub heater_power_w: f64,
        /// Heater resistance, eq. (24), Ohm.
        pub heater_resistance_ohm: f64,
        /// Vapour volume in the chamber `V`, m^3.
        pub vapour_volume_m3: f64,
        /// Liquid mass in the chamber, kg.
        pub chamber_liquid_kg: f64,
        /// Vapour mass in the chamber, kg.
        pub chamber_vapour_kg: f64,
        /// Force of the thrust on the body, `F e` along the thruster's direction, body axes, N.
        pub force_n: [f64; 3],
        /// Torque of the thrust about the centre of mass, `(d x e) F`, eq. (9), body axes, N m.
        pub torque_about_cm_n_m: [f64; 3],
        /// Impulse of this thruster so far, the integral of `F` (the integrator's quadrature:
        /// exact over any interval, the difference of two samples), N s.
        pub impulse_n_s: f64,
    }
}

sample_part! {
    /// One solenoid microvalve (drive, coil, plunger and liquid flow) at one instant.
    pub struct ValveSample {
        /// Coil voltage at this instant, V.
        pub voltage_v: f64,
        /// PWM duty of the current period, in [0, 1].
        pub duty: f64,
        /// Coil current, A.
        pub current_a: f64,
        /// Plunger position from the seat, m.
        pub plunger_position_m: f64,
        /// Plunger velocity (quasi-steady), m/s.
        pub plunger_velocity_m_s: f64,
        /// Magnetic force on the plunger, N.
        pub magnetic_force_n: f64,
        /// Liquid mass flow through the valve `m1`, eq. (35), kg/s.
        pub mass_flow_kg_s: f64,
        /// Electrical power into the valve coil, `V i`, W.
        pub coil_power_w: f64,
    }
}

sample_part! {
    /// The attitude and its control at one instant.
    pub struct AttitudeSample {
        /// Attitude quaternion `[w, x, y, z]`, body to inertial.
        pub quaternion: [f64; 4],
        /// Body rate `[x, y, z]` in body axes, rad/s.
        pub rate_rad_s: [f64; 3],
        /// ZYX Euler angles `[roll, pitch, yaw]`, deg.
        pub euler_deg: [f64; 3],
        /// Commanded attitude quaternion `[w, x, y, z]` (identity when attitude control is
        /// off).
        pub target_quaternion: [f64; 4],
        /// Commanded ZYX Euler angles `[roll, pitch, yaw]`, deg.
        pub target_euler_deg: [f64; 3],
        /// Angle between the attitude and the commanded attitude, deg.
        pub error_deg: f64,
        /// Torque commanded by the attitude PD law (37) in body axes (zero when off), N m.
        pub torque_command_n_m: [f64; 3],
        /// Part of the commanded torque the allocation could not deliver within the thrust
        /// limits (command minus allocated `B F`) in body axes (zero when off), N m.
        pub unmet_torque_n_m: [f64; 3],
        /// Torque of the thrusters in body axes, eq. (9), N m.
        pub torque_n_m: [f64; 3],
    }
}

sample_part! {
    /// The propulsion totals at one instant.
    pub struct TotalsSample {
        /// Sum of the thrusts, N.
        pub total_thrust_n: f64,
        /// Impulse of the thrusters so far, N s.
        pub total_impulse_n_s: f64,
        /// Propellant expelled through the nozzles so far, kg.
        pub propellant_expelled_kg: f64,
        /// Specific impulse of the run so far, eq. (7), s.
        pub mean_specific_impulse_s: f64,
        /// Electrical power of every heater and valve coil at this instant, W.
        pub total_electrical_power_w: f64,
        /// Sum of the thrusters' forces on the body, body axes, N.
        pub total_force_n: [f64; 3],
        /// Linear impulse so far, the sum of `e ∫F dt` (exact: the quadratures), body axes,
        /// N s; the difference of two samples is what a body takes over that interval.
        pub total_impulse_vector_n_s: [f64; 3],
        /// Angular impulse about the centre of mass so far, the sum of `(d x e) ∫F dt`
        /// (exact), body axes, N m s.
        pub total_angular_impulse_n_m_s: [f64; 3],
    }
}

/// Everything one valve + thruster channel does at one instant: its thruster and its valve.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ChannelSample {
    /// The thruster.
    pub thruster: ThrusterSample,
    /// The valve.
    pub valve: ValveSample,
}

/// The whole system at one instant. Serialised with `channels` the list of the
/// [`Self::channel_count`] channels' samples and the totals' fields at the top level.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Simulated time, s.
    pub time_s: f64,
    /// Simulated time, ns, from an integer tick count (exact).
    pub time_ns: u64,
    /// The tank.
    pub tank: TankSample,
    /// Number of channels: the first this many of `channel_samples` are filled in.
    pub channel_count: usize,
    /// The channels (the first [`Self::channel_count`]; see [`Self::channels`]).
    pub channel_samples: [ChannelSample; MAX_THRUSTERS],
    /// Attitude.
    pub attitude: AttitudeSample,
    /// The propulsion totals.
    pub totals: TotalsSample,
}

impl Serialize for Sample {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut st = serializer.serialize_struct("Sample", 5 + TotalsSample::FIELDS.len())?;
        st.serialize_field("time_s", &self.time_s)?;
        st.serialize_field("time_ns", &self.time_ns)?;
        st.serialize_field("tank", &self.tank)?;
        st.serialize_field("channels", self.channels())?;
        st.serialize_field("attitude", &self.attitude)?;
        self.totals.serialize_fields(&mut st)?;
        st.end()
    }
}

impl Sample {
    /// The channels' samples.
    #[inline]
    pub fn channels(&self) -> &[ChannelSample] {
        &self.channel_samples[..self.channel_count]
    }
}

/// Every part's fields, by part name (`tank`, `thruster`, `valve`, `attitude`, `totals`).
pub const PARTS: [(&str, &[FieldDoc]); 5] = [
    ("tank", TankSample::FIELDS),
    ("thruster", ThrusterSample::FIELDS),
    ("valve", ValveSample::FIELDS),
    ("attitude", AttitudeSample::FIELDS),
    ("totals", TotalsSample::FIELDS),
];

/// The description of a sample field by name, from whichever part has it (the names are
/// unique across the parts; see the test).
pub fn describe(field: &str) -> Option<String> {
    PARTS.iter().flat_map(|(_, fields)| fields.iter()).find(|f| f.name == field).map(FieldDoc::description)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_tables_list_exactly_the_serialised_fields() {
        fn check<T: SamplePart>() {
            // The derived serialisation writes exactly the table's fields, in its order.
            let text = serde_json::to_string(&T::default()).unwrap();
            let at: Vec<usize> =
                T::FIELDS.iter().map(|f| text.find(&format!("\"{}\":", f.name)).unwrap()).collect();
            assert!(at.windows(2).all(|w| w[0] < w[1]), "{text}");
            assert_eq!(text.matches("\":").count(), T::FIELDS.len(), "{text}");
            for f in T::FIELDS {
                let d = f.description();
                assert!(!d.is_empty() && !d.starts_with(' ') && d.ends_with('.'), "{}: {d:?}", f.name);
            }
        }
        check::<TankSample>();
        check::<ThrusterSample>();
        check::<ValveSample>();
        check::<AttitudeSample>();
        check::<TotalsSample>();
    }

    #[test]
    fn field_names_are_unique_across_the_parts() {
        let mut names: Vec<&str> =
            PARTS.iter().flat_map(|(_, fields)| fields.iter()).map(|f| f.name).collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n);
        assert_eq!(describe("thrust_n").as_deref(), Some("Thrust, eq. (1), N."));
        assert_eq!(describe("no_such_field"), None);
    }

    #[test]
    fn a_sample_serialises_its_channels_and_its_totals_at_the_top_level() {
        let s = Sample { channel_count: 2, ..Sample::default() };
        let v = serde_json::to_value(s).unwrap();
        assert_eq!(v["channels"].as_array().unwrap().len(), 2);
        assert!(v["channels"][1]["valve"]["duty"].is_number());
        assert!(v["total_thrust_n"].is_number());
        assert!(v.get("totals").is_none());
    }
}
