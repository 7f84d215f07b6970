//! The `vlm.*` payloads: the core's sample parts serialised as they are ([`Stamped`]: the
//! log's time stamp, then every field of the part), with the floats rounded to
//! [`SIGNIFICANT_DIGITS`] by a serialiser adaptor ([`Rounded`]). A field added to a part in
//! vlm-core (`system::sample`) is logged, and described in its schema, without an edit here.
//!
//! | topic | part |
//! |---|---|
//! | `/tank` | [`TankSample`] |
//! | `/thruster/<c>` | [`ThrusterSample`] of channel `c` |
//! | `/valve/<c>` | [`ValveSample`] of channel `c` |
//! | `/attitude` | [`AttitudeSample`] |
//! | `/totals` | [`TotalsSample`] |
//! | `/control` | [`ControlMsg`]: the controllers' outputs gathered from the attitude and every thruster |

use serde::Serialize;
use serde::ser::{self, SerializeStruct};
#[cfg(doc)]
use vlm_core::system::{AttitudeSample, TankSample, ThrusterSample, TotalsSample, ValveSample};
use vlm_core::system::{Sample, SamplePart};

/// Significant digits of the logged floats. The integrator's relative tolerance is 1e-6
/// (1e-13 at the tightest the scenario allows): the digits dropped are below its error, and
/// the shorter numbers keep the paper scenario's log near 40 MB instead of 50 MB (full
/// precision: the run summary and the attached scenario).
pub const SIGNIFICANT_DIGITS: i32 = 12;

/// `v` rounded to [`SIGNIFICANT_DIGITS`] (the nearest double to the rounded decimal, so
/// that serde_json prints at most that many digits).
pub fn r(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = v.abs().log10().floor() as i32;
    let p = SIGNIFICANT_DIGITS - 1 - e;
    // 10^p is exact up to 10^22; beyond, through the decimal text.
    if !(-22..=22).contains(&p) {
        return format!("{v:.*e}", (SIGNIFICANT_DIGITS - 1) as usize).parse().unwrap_or(v);
    }
    let scale = 10f64.powi(p.abs());
    if p >= 0 { (v * scale).round() / scale } else { (v / scale).round() * scale }
}

/// A sample part as a log message: `time_s` (exact), then the part's fields, rounded.
#[derive(Debug, Clone, Copy)]
pub struct Stamped<'a, P> {
    /// Simulated time, s.
    pub time_s: f64,
    /// The part.
    pub part: &'a P,
}

impl<P: SamplePart> Serialize for Stamped<'_, P> {
    fn serialize<S: ser::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut st = serializer.serialize_struct("Stamped", 1 + P::FIELDS.len())?;
        st.serialize_field("time_s", &self.time_s)?;
        self.part.serialize_fields(&mut RoundedFields(&mut st))?;
        st.end()
    }
}

/// `/control`: the controllers' outputs, gathered from the attitude part (the torque
/// command and what the allocation left unmet) and every thruster (its thrust reference).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ControlMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Torque commanded by the PD law, N m.
    pub torque_command_n_m: [f64; 3],
    /// Part of the commanded torque the allocation could not deliver, N m.
    pub unmet_torque_n_m: [f64; 3],
    /// Thrust reference of each valve loop, N (one per thruster).
    pub thrust_command_n: Vec<f64>,
}

/// `/control` of a sample.
pub fn control(s: &Sample) -> ControlMsg {
    ControlMsg {
        time_s: s.time_s,
        torque_command_n_m: s.attitude.torque_command_n_m.map(r),
        unmet_torque_n_m: s.attitude.unmet_torque_n_m.map(r),
        thrust_command_n: s.channels().iter().map(|c| r(c.thruster.thrust_command_n)).collect(),
    }
}

/// A value serialised with every float rounded by [`r`] (at any depth: fields, array
/// elements, options; a map is an error).
#[derive(Debug, Clone, Copy)]
pub struct Rounded<'a, T: ?Sized>(pub &'a T);

impl<T: ?Sized + Serialize> Serialize for Rounded<'_, T> {
    fn serialize<S: ser::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(Rounding(serializer))
    }
}

/// Writes a part's fields into a struct being serialised, each [`Rounded`].
struct RoundedFields<'a, S>(&'a mut S);

impl<S: SerializeStruct> SerializeStruct for RoundedFields<'_, S> {
    type Ok = ();
    type Error = S::Error;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), S::Error> {
        self.0.serialize_field(key, &Rounded(value))
    }
    fn end(self) -> Result<(), S::Error> {
        Ok(())
    }
}

/// The serialiser adaptor behind [`Rounded`]: floats through [`r`], compounds wrapped so
/// that their elements are rounded too, everything else passed on.
struct Rounding<S>(S);

/// A compound of the inner serialiser whose elements are [`Rounded`].
struct Wrap<C>(C);

macro_rules! forward {
    ($($method:ident($ty:ty)),* $(,)?) => {
        $(fn $method(self, v: $ty) -> Result<S::Ok, S::Error> { self.0.$method(v) })*
    };
}

impl<S: ser::Serializer> ser::Serializer for Rounding<S> {
    type Ok = S::Ok;
    type Error = S::Error;
    type SerializeSeq = Wrap<S::SerializeSeq>;
    type SerializeTuple = Wrap<S::SerializeTuple>;
    type SerializeTupleStruct = Wrap<S::SerializeTupleStruct>;
    type SerializeTupleVariant = Wrap<S::SerializeTupleVariant>;
    type SerializeMap = ser::Impossible<S::Ok, S::Error>;
    type SerializeStruct = Wrap<S::SerializeStruct>;
    type SerializeStructVariant = Wrap<S::SerializeStructVariant>;

    forward!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
    );

    fn serialize_f64(self, v: f64) -> Result<S::Ok, S::Error> {
        self.0.serialize_f64(r(v))
    }
    fn serialize_none(self) -> Result<S::Ok, S::Error> {
        self.0.serialize_none()
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<S::Ok, S::Error> {
        self.0.serialize_some(&Rounded(value))
    }
    fn serialize_unit(self) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit()
    }
    fn serialize_unit_struct(self, name: &'static str) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit_struct(name)
    }
    fn serialize_unit_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
    ) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit_variant(name, index, variant)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        name: &'static str,
        value: &T,
    ) -> Result<S::Ok, S::Error> {
        self.0.serialize_newtype_struct(name, &Rounded(value))
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<S::Ok, S::Error> {
        self.0.serialize_newtype_variant(name, index, variant, &Rounded(value))
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Self::SerializeSeq, S::Error> {
        self.0.serialize_seq(len).map(Wrap)
    }
    fn serialize_tuple(self, len: usize) -> Result<Self::SerializeTuple, S::Error> {
        self.0.serialize_tuple(len).map(Wrap)
    }
    fn serialize_tuple_struct(
        self,
        name: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleStruct, S::Error> {
        self.0.serialize_tuple_struct(name, len).map(Wrap)
    }
    fn serialize_tuple_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleVariant, S::Error> {
        self.0.serialize_tuple_variant(name, index, variant, len).map(Wrap)
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Self::SerializeMap, S::Error> {
        // No sample part has a map; a message with one would log unrounded floats.
        Err(ser::Error::custom("a map in a logged message: not rounded (the sample parts have none)"))
    }
    fn serialize_struct(self, name: &'static str, len: usize) -> Result<Self::SerializeStruct, S::Error> {
        self.0.serialize_struct(name, len).map(Wrap)
    }
    fn serialize_struct_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeStructVariant, S::Error> {
        self.0.serialize_struct_variant(name, index, variant, len).map(Wrap)
    }
}

/// Implements a compound trait for [`Wrap`]: each element method passes its value on
/// [`Rounded`], `end` passes on.
macro_rules! wrap_compound {
    ($trait:ident, $method:ident $(, $key:ty)?) => {
        impl<C: ser::$trait> ser::$trait for Wrap<C> {
            type Ok = C::Ok;
            type Error = C::Error;
            fn $method<T: ?Sized + Serialize>(&mut self, $(key: $key,)? value: &T) -> Result<(), C::Error> {
                self.0.$method($(wrap_compound!(@key key, $key),)? &Rounded(value))
            }
            fn end(self) -> Result<C::Ok, C::Error> {
                self.0.end()
            }
        }
    };
    (@key $k:ident, $key:ty) => { $k };
}

wrap_compound!(SerializeSeq, serialize_element);
wrap_compound!(SerializeTuple, serialize_element);
wrap_compound!(SerializeTupleStruct, serialize_field);
wrap_compound!(SerializeTupleVariant, serialize_field);
wrap_compound!(SerializeStruct, serialize_field, &'static str);
wrap_compound!(SerializeStructVariant, serialize_field, &'static str);

#[cfg(test)]
mod tests {
    use super::*;
    use vlm_core::system::{AttitudeSample, ThrusterSample};

    #[test]
    fn a_stamped_part_is_its_fields_rounded_after_an_exact_time() {
        let part = ThrusterSample { thrust_n: 9.607594690106538e-7, ..ThrusterSample::default() };
        let msg = Stamped { time_s: 0.123_456_789_012_345_67, part: &part };
        // The text has the time stamp, then the core's fields in the core's order.
        let text = serde_json::to_string(&msg).unwrap();
        let mut names = vec!["time_s"];
        names.extend(ThrusterSample::FIELDS.iter().map(|f| f.name));
        let at: Vec<usize> = names.iter().map(|n| text.find(&format!("\"{n}\":")).unwrap()).collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{text}");
        assert_eq!(text.matches(':').count(), names.len());
        let v = serde_json::to_value(msg).unwrap();
        assert_eq!(v["time_s"], 0.123_456_789_012_345_67);
        assert_eq!(v["thrust_n"], r(9.607594690106538e-7));
    }

    #[test]
    fn arrays_are_rounded_element_by_element() {
        let part = AttitudeSample {
            quaternion: [0.1234567890123456, 1.0, -2.0e-13 / 3.0, 0.0],
            ..AttitudeSample::default()
        };
        let v = serde_json::to_value(Stamped { time_s: 0.0, part: &part }).unwrap();
        let q: Vec<f64> = v["quaternion"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(q, part.quaternion.map(r).to_vec());
        assert_ne!(q[0], part.quaternion[0]);
    }
}
