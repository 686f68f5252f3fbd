//! Shared test helpers: a serde serializer that records the shape of a value (field names in
//! serialization order, primitive kinds, nesting), and sample values of every message type.

#![allow(dead_code)]

use std::fmt;

use msgs::builtin_interfaces::Time;
use msgs::can_msgs::Frame;
use msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use msgs::geometry_msgs::{Vector3, Wrench, WrenchStamped};
use msgs::harvester_msgs::{FieldObservation, PlcStatus, SpeedCommand, VibrationCommand};
use msgs::rosgraph_msgs::Clock;
use msgs::std_msgs::Header;
use serde::ser::{self, Serialize};

/// What serde saw of a value.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Bool,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Str,
    /// A length-prefixed sequence and the shapes of its elements.
    Seq(Vec<Shape>),
    /// A fixed-length tuple/array.
    Tuple(Vec<Shape>),
    /// A struct: serde name and (field, shape) in serialization order.
    Struct(&'static str, Vec<(&'static str, Shape)>),
    /// Anything CDR messages should not contain (options, maps, enums, ...).
    Other(String),
}

/// Records the shape of `value`.
pub fn shape_of<T: Serialize>(value: &T) -> Shape {
    value
        .serialize(ShapeSer)
        .expect("shape serializer never fails")
}

#[derive(Debug)]
pub struct ShapeError(String);

impl fmt::Display for ShapeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for ShapeError {}
impl ser::Error for ShapeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        ShapeError(msg.to_string())
    }
}

struct ShapeSer;

pub struct SeqRec {
    items: Vec<Shape>,
    fixed: bool,
}

pub struct StructRec {
    name: &'static str,
    fields: Vec<(&'static str, Shape)>,
}

impl ser::Serializer for ShapeSer {
    type Ok = Shape;
    type Error = ShapeError;
    type SerializeSeq = SeqRec;
    type SerializeTuple = SeqRec;
    type SerializeTupleStruct = SeqRec;
    type SerializeTupleVariant = SeqRec;
    type SerializeMap = SeqRec;
    type SerializeStruct = StructRec;
    type SerializeStructVariant = StructRec;

    fn serialize_bool(self, _: bool) -> Result<Shape, ShapeError> {
        Ok(Shape::Bool)
    }
    fn serialize_i8(self, _: i8) -> Result<Shape, ShapeError> {
        Ok(Shape::I8)
    }
    fn serialize_i16(self, _: i16) -> Result<Shape, ShapeError> {
        Ok(Shape::I16)
    }
    fn serialize_i32(self, _: i32) -> Result<Shape, ShapeError> {
        Ok(Shape::I32)
    }
    fn serialize_i64(self, _: i64) -> Result<Shape, ShapeError> {
        Ok(Shape::I64)
    }
    fn serialize_u8(self, _: u8) -> Result<Shape, ShapeError> {
        Ok(Shape::U8)
    }
    fn serialize_u16(self, _: u16) -> Result<Shape, ShapeError> {
        Ok(Shape::U16)
    }
    fn serialize_u32(self, _: u32) -> Result<Shape, ShapeError> {
        Ok(Shape::U32)
    }
    fn serialize_u64(self, _: u64) -> Result<Shape, ShapeError> {
        Ok(Shape::U64)
    }
    fn serialize_f32(self, _: f32) -> Result<Shape, ShapeError> {
        Ok(Shape::F32)
    }
    fn serialize_f64(self, _: f64) -> Result<Shape, ShapeError> {
        Ok(Shape::F64)
    }
    fn serialize_char(self, _: char) -> Result<Shape, ShapeError> {
        Ok(Shape::Other("char".into()))
    }
    fn serialize_str(self, _: &str) -> Result<Shape, ShapeError> {
        Ok(Shape::Str)
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<Shape, ShapeError> {
        Ok(Shape::Seq(vec![Shape::U8; v.len()]))
    }
    fn serialize_none(self) -> Result<Shape, ShapeError> {
        Ok(Shape::Other("option".into()))
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Shape, ShapeError> {
        Ok(Shape::Other("option".into()))
    }
    fn serialize_unit(self) -> Result<Shape, ShapeError> {
        Ok(Shape::Other("unit".into()))
    }
    fn serialize_unit_struct(self, name: &'static str) -> Result<Shape, ShapeError> {
        Ok(Shape::Other(format!("unit struct {name}")))
    }
    fn serialize_unit_variant(
        self,
        name: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<Shape, ShapeError> {
        Ok(Shape::Other(format!("enum {name}")))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<Shape, ShapeError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        name: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Shape, ShapeError> {
        Ok(Shape::Other(format!("enum {name}")))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<SeqRec, ShapeError> {
        Ok(SeqRec {
            items: Vec::new(),
            fixed: false,
        })
    }
    fn serialize_tuple(self, _: usize) -> Result<SeqRec, ShapeError> {
        Ok(SeqRec {
            items: Vec::new(),
            fixed: true,
        })
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<SeqRec, ShapeError> {
        Ok(SeqRec {
            items: Vec::new(),
            fixed: true,
        })
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<SeqRec, ShapeError> {
        Err(ShapeError("tuple variant".into()))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<SeqRec, ShapeError> {
        Err(ShapeError("map".into()))
    }
    fn serialize_struct(self, name: &'static str, _: usize) -> Result<StructRec, ShapeError> {
        Ok(StructRec {
            name,
            fields: Vec::new(),
        })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<StructRec, ShapeError> {
        Err(ShapeError("struct variant".into()))
    }
}

impl SeqRec {
    fn push<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.items.push(v.serialize(ShapeSer)?);
        Ok(())
    }
    fn finish(self) -> Shape {
        if self.fixed {
            Shape::Tuple(self.items)
        } else {
            Shape::Seq(self.items)
        }
    }
}

impl ser::SerializeSeq for SeqRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.push(v)
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(self.finish())
    }
}
impl ser::SerializeTuple for SeqRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.push(v)
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(self.finish())
    }
}
impl ser::SerializeTupleStruct for SeqRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.push(v)
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(self.finish())
    }
}
impl ser::SerializeTupleVariant for SeqRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.push(v)
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(self.finish())
    }
}
impl ser::SerializeMap for SeqRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.push(v)
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), ShapeError> {
        self.push(v)
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(self.finish())
    }
}
impl ser::SerializeStruct for StructRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), ShapeError> {
        self.fields.push((key, v.serialize(ShapeSer)?));
        Ok(())
    }
    fn skip_field(&mut self, key: &'static str) -> Result<(), ShapeError> {
        // A skipped field would vanish from the CDR stream: record it so the test fails.
        self.fields.push((key, Shape::Other("skipped".into())));
        Ok(())
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(Shape::Struct(self.name, self.fields))
    }
}
impl ser::SerializeStructVariant for StructRec {
    type Ok = Shape;
    type Error = ShapeError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), ShapeError> {
        self.fields.push((key, v.serialize(ShapeSer)?));
        Ok(())
    }
    fn end(self) -> Result<Shape, ShapeError> {
        Ok(Shape::Struct(self.name, self.fields))
    }
}

// ---------------------------------------------------------------------------------------------
// Sample values: non-default everywhere, non-empty sequences, so that shapes and round trips see
// every element type.

pub fn time() -> Time {
    Time {
        sec: 1_700_000_123,
        nanosec: 456_789_000,
    }
}

pub fn header() -> Header {
    Header::new(time(), "shovel_link")
}

pub fn vector3() -> Vector3 {
    Vector3::new(-12_000.5, 3.25, 1e-9)
}

pub fn wrench() -> Wrench {
    Wrench {
        force: vector3(),
        torque: Vector3::new(0.1, -0.2, 0.3),
    }
}

pub fn wrench_stamped() -> WrenchStamped {
    WrenchStamped {
        header: header(),
        wrench: wrench(),
    }
}

pub fn clock() -> Clock {
    Clock { clock: time() }
}

pub fn key_value() -> KeyValue {
    KeyValue::new("real_time_factor", 0.93)
}

pub fn diagnostic_status() -> DiagnosticStatus {
    DiagnosticStatus {
        level: DiagnosticStatus::WARN,
        name: "twin: DEM solver".into(),
        message: "below real time — ü".into(),
        hardware_id: "twin".into(),
        values: vec![key_value(), KeyValue::new("particles", 20_000)],
    }
}

pub fn diagnostic_array() -> DiagnosticArray {
    DiagnosticArray {
        header: header(),
        status: vec![
            diagnostic_status(),
            DiagnosticStatus {
                values: vec![KeyValue::default()],
                ..DiagnosticStatus::default()
            },
        ],
    }
}

pub fn plc_status() -> PlcStatus {
    PlcStatus {
        header: Header::new(time(), "hitch_link"),
        sequence_number: u32::MAX,
        draught_force_n: 12_345.678,
        vibration_frequency_hz: 12.5,
        vibration_amplitude_m: 0.012,
        forward_speed_kmh: 3.6,
        working_depth_m: 0.25,
        vibration_frequency_setpoint_hz: 12.0,
        forward_speed_setpoint_kmh: 4.0,
        vibration_state: PlcStatus::VIBRATION_RAMPING,
    }
}

pub fn vibration_command() -> VibrationCommand {
    VibrationCommand {
        header: Header::new(time(), ""),
        frequency_hz: 15.0,
    }
}

pub fn speed_command() -> SpeedCommand {
    SpeedCommand {
        header: Header::new(time(), ""),
        speed_kmh: 5.5,
    }
}

pub fn field_observation() -> FieldObservation {
    FieldObservation {
        header: Header::new(time(), ""),
        source: "field trial 2025, plot 3".into(),
        label: "f=10 Hz, v=3 km/h, rep 2".into(),
        frequency_hz: 10.0,
        speed_kmh: 3.0,
        soil: "sandy_loam".into(),
        depth_m: 0.3,
        draught_n: 8_500.0,
        drawbar_power_kw: 21.5,
    }
}

pub fn can_frame() -> Frame {
    Frame {
        header: Header::new(time(), "rx"),
        id: 0x18FF_2081,
        is_rtr: false,
        is_extended: true,
        is_error: false,
        dlc: 8,
        data: [1, 2, 3, 4, 5, 6, 7, 0xAB],
    }
}
