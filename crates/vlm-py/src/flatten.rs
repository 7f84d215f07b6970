//! Flattens a recorded `Sample` (a nested `Serialize` struct) into named numeric columns.
//!
//! A minimal serde `Serializer` walks the sample in field order and pushes every number
//! (bools as 0/1, `None` as NaN) into a vector; the names are worked out once, from the
//! field path of each number, so a field added to `Sample` in `vlm-core` appears as a new
//! signal without a change here.
//!
//! # Naming scheme (SI units are in the core's field names)
//! - `time_s` and `time_ns` are not signals: they are `Run.t`.
//! - Nested structs join with dots: `tank.pressure_pa`, `attitude.error_deg`.
//! - Channel `c` (`channels[c]`) has the core's two parts, its thruster and its valve:
//!   `thruster{c}.<f>` (`thrust_n`, `chamber_pressure_pa`, ...) and `valve{c}.<f>` (`duty`,
//!   `current_a`, `mass_flow_kg_s`, ...), the fields of `ThrusterSample` and `ValveSample`.
//! - Fixed-size arrays name their components: quaternions `.w .x .y .z`, Euler angles
//!   `.roll .pitch .yaw`, other 3-vectors `.x .y .z` (body axes); anything else `.0 .1 ...`.
//! - Top-level totals keep their names: `total_thrust_n`, `total_impulse_n_s`,
//!   `propellant_expelled_kg`, `mean_specific_impulse_s`.

use std::fmt;

use serde::ser::{self, Impossible, Serialize};

/// One step of a field path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seg {
    /// A struct field.
    Field(&'static str),
    /// An array element.
    Index(usize),
}

/// Collects the numbers of a value in serialisation order (and, once, their paths).
#[derive(Debug, Default)]
pub struct Flattener {
    /// The numbers.
    pub values: Vec<f64>,
    /// The path of each number, when requested.
    pub paths: Option<Vec<Vec<Seg>>>,
    path: Vec<Seg>,
    counters: Vec<usize>,
}

impl Flattener {
    /// Flattens `value` into `self.values` (cleared first).
    ///
    /// # Errors
    ///
    /// A value with a map or enum-with-data inside (not used by `Sample`).
    pub fn flatten<T: Serialize>(&mut self, value: &T) -> Result<(), FlattenError> {
        self.values.clear();
        self.path.clear();
        self.counters.clear();
        value.serialize(&mut *self)
    }

    fn leaf(&mut self, v: f64) {
        self.values.push(v);
        if let Some(paths) = &mut self.paths {
            paths.push(self.path.clone());
        }
    }
}

/// A value the flattener cannot represent.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlattenError(String);

impl fmt::Display for FlattenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FlattenError {}

impl ser::Error for FlattenError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

fn unsupported<T>(what: &str) -> Result<T, FlattenError> {
    Err(FlattenError(format!("cannot flatten a {what}")))
}

impl ser::Serializer for &mut Flattener {
    type Ok = ();
    type Error = FlattenError;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Impossible<(), FlattenError>;
    type SerializeMap = Impossible<(), FlattenError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), FlattenError>;

    fn serialize_bool(self, v: bool) -> Result<(), FlattenError> {
        self.leaf(if v { 1.0 } else { 0.0 });
        Ok(())
    }
    fn serialize_i8(self, v: i8) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_i16(self, v: i16) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_i32(self, v: i32) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_i64(self, v: i64) -> Result<(), FlattenError> {
        self.serialize_f64(v as f64)
    }
    fn serialize_u8(self, v: u8) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_u16(self, v: u16) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_u32(self, v: u32) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_u64(self, v: u64) -> Result<(), FlattenError> {
        self.serialize_f64(v as f64)
    }
    fn serialize_f32(self, v: f32) -> Result<(), FlattenError> {
        self.serialize_f64(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<(), FlattenError> {
        self.leaf(v);
        Ok(())
    }
    // Text is not a signal.
    fn serialize_char(self, _v: char) -> Result<(), FlattenError> {
        Ok(())
    }
    fn serialize_str(self, _v: &str) -> Result<(), FlattenError> {
        Ok(())
    }
    fn serialize_bytes(self, _v: &[u8]) -> Result<(), FlattenError> {
        Ok(())
    }
    fn serialize_none(self) -> Result<(), FlattenError> {
        self.leaf(f64::NAN);
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<(), FlattenError> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), FlattenError> {
        Ok(())
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<(), FlattenError> {
        Ok(())
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
    ) -> Result<(), FlattenError> {
        Ok(())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<(), FlattenError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        value: &T,
    ) -> Result<(), FlattenError> {
        value.serialize(self)
    }
    fn serialize_seq(self, _len: Option<usize>) -> Result<Self, FlattenError> {
        self.counters.push(0);
        Ok(self)
    }
    fn serialize_tuple(self, _len: usize) -> Result<Self, FlattenError> {
        self.counters.push(0);
        Ok(self)
    }
    fn serialize_tuple_struct(self, _name: &'static str, _len: usize) -> Result<Self, FlattenError> {
        self.counters.push(0);
        Ok(self)
    }
    fn serialize_tuple_variant(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _len: usize,
    ) -> Result<Self::SerializeTupleVariant, FlattenError> {
        unsupported("tuple variant")
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Self::SerializeMap, FlattenError> {
        unsupported("map")
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self, FlattenError> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _len: usize,
    ) -> Result<Self::SerializeStructVariant, FlattenError> {
        unsupported("struct variant")
    }
}

impl Flattener {
    fn element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), FlattenError> {
        let i = self.counters.last().copied().unwrap_or(0);
        self.path.push(Seg::Index(i));
        value.serialize(&mut *self)?;
        self.path.pop();
        if let Some(c) = self.counters.last_mut() {
            *c += 1;
        }
        Ok(())
    }

    fn end_sequence(&mut self) {
        self.counters.pop();
    }
}

impl ser::SerializeSeq for &mut Flattener {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), FlattenError> {
        self.element(value)
    }
    fn end(self) -> Result<(), FlattenError> {
        self.end_sequence();
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Flattener {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), FlattenError> {
        self.element(value)
    }
    fn end(self) -> Result<(), FlattenError> {
        self.end_sequence();
        Ok(())
    }
}

impl ser::SerializeTupleStruct for &mut Flattener {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), FlattenError> {
        self.element(value)
    }
    fn end(self) -> Result<(), FlattenError> {
        self.end_sequence();
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Flattener {
    type Ok = ();
    type Error = FlattenError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), FlattenError> {
        self.path.push(Seg::Field(key));
        value.serialize(&mut **self)?;
        self.path.pop();
        Ok(())
    }
    fn end(self) -> Result<(), FlattenError> {
        Ok(())
    }
}

/// The signal name of a sample's field path (`None`: not a signal).
pub fn signal_name(path: &[Seg]) -> Option<String> {
    match path {
        [Seg::Field("time_s" | "time_ns")] => return None,
        [Seg::Field("channels"), Seg::Index(c), Seg::Field(part), Seg::Field(field), rest @ ..] => {
            let mut s = format!("{part}{c}.{field}");
            append(&mut s, field, rest);
            return Some(s);
        }
        _ => {}
    }
    let mut s = String::new();
    append(&mut s, "", path);
    Some(s)
}

fn append(s: &mut String, mut parent: &str, rest: &[Seg]) {
    for seg in rest {
        if !s.is_empty() {
            s.push('.');
        }
        match seg {
            Seg::Field(f) => {
                s.push_str(f);
                parent = f;
            }
            Seg::Index(i) => s.push_str(&vlm_core::system::sample::component_name(parent, *i)),
        }
    }
}

/// Which numbers of a flattened sample are signals, and their names.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Index into the flattened values of each signal.
    pub keep: Vec<usize>,
    /// The signal names.
    pub names: Vec<String>,
    /// The sample field of each signal (its last field name: `thrust_n` for
    /// `thruster0.thrust_n`, `quaternion` for `attitude.quaternion.w`).
    pub fields: Vec<&'static str>,
    /// Index into the flattened values of `time_s`.
    pub time: usize,
}

impl Layout {
    /// The layout of `sample`'s type.
    ///
    /// # Errors
    ///
    /// If the type cannot be flattened or has no `time_s`.
    pub fn of<T: Serialize>(sample: &T) -> Result<Self, FlattenError> {
        let mut f = Flattener { paths: Some(Vec::new()), ..Flattener::default() };
        f.flatten(sample)?;
        let paths = f.paths.unwrap_or_default();
        let mut keep = Vec::new();
        let mut names = Vec::new();
        let mut fields = Vec::new();
        let mut time = None;
        for (i, p) in paths.iter().enumerate() {
            if p.as_slice() == [Seg::Field("time_s")] {
                time = Some(i);
            }
            if let Some(name) = signal_name(p) {
                keep.push(i);
                names.push(name);
                fields.push(
                    p.iter()
                        .rev()
                        .find_map(|s| if let Seg::Field(f) = s { Some(*f) } else { None })
                        .unwrap_or(""),
                );
            }
        }
        let time = time.ok_or_else(|| FlattenError("the sample has no time_s".to_owned()))?;
        Ok(Self { keep, names, fields, time })
    }
}
