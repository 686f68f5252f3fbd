//! REP-2011 type hashes (`RIHS01_<sha256 hex>`), as ROS 2 (Iron and later) computes them.
//!
//! ROS identifies a message type by the SHA-256 of its *type description*: the type's fields
//! plus the fields of every message type it refers to, directly or indirectly. rosbag2 stores
//! the hash in each MCAP channel's metadata (`topic_type_hash`) and in `metadata.yaml`
//! (`type_description_hash`). This module follows `rosidl_generator_type_description` 4.9.5
//! (the generator that writes the `.json` files next to the installed `.msg` files):
//!
//! * each field becomes `name` plus a `type` of `type_id` (the `FIELD_TYPE_*` constants of
//!   `type_description_interfaces/msg/FieldType`), `capacity` (array size or sequence bound,
//!   else 0), `string_capacity` (bound of `string<=N`, else 0) and `nested_type_name`
//!   (`pkg/msg/Name` for message fields, else empty);
//! * `.msg` types map as `rosidl_adapter` maps them to IDL first: `char` is `uint8`, `byte` is
//!   `octet`, and a message without fields gets rosidl's placeholder
//!   `uint8 structure_needs_at_least_one_member`;
//! * constants, comments and default values are not part of the hash;
//! * the referenced types are sorted by type name;
//! * the hashed text is `json.dumps(..., separators=(', ', ': '), ensure_ascii=True)` of
//!   `{"type_description": ..., "referenced_type_descriptions": [...]}`, keys in that order.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use super::msg_def::{split_type_name, ArrayKind, BaseType, FieldType, MsgDef, Primitive};
use super::schema::SEPARATOR;
use crate::MsgError;

/// Prefix of a version-1 type hash string (REP-2011 "RIHS01").
pub const RIHS01_PREFIX: &str = "RIHS01_";

/// Deepest nesting followed before giving up (as for schemas).
const MAX_DEPTH: usize = 50;

/// Name of the field rosidl adds to a message that has none (C and IDL need a member).
pub const EMPTY_STRUCT_FIELD: &str = "structure_needs_at_least_one_member";

/// The type of a field in a type description (`type_description_interfaces/msg/FieldType`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldTypeDescription {
    /// One of the `FIELD_TYPE_*` ids, e.g. 11 = `FIELD_TYPE_DOUBLE`, 145 = nested-type sequence.
    pub type_id: u8,
    /// Size of a fixed array or bound of a bounded sequence; 0 otherwise.
    pub capacity: u64,
    /// Bound of a bounded string (also of the elements of a string array); 0 otherwise.
    pub string_capacity: u64,
    /// `pkg/msg/Name` for message fields (and arrays of them); empty otherwise.
    pub nested_type_name: String,
}

impl FieldTypeDescription {
    /// The description of a parsed `.msg` field type.
    pub fn from_field_type(ty: &FieldType) -> FieldTypeDescription {
        let (value_id, string_capacity, nested_type_name) = match &ty.base {
            BaseType::Primitive(p) => (primitive_type_id(*p), 0, String::new()),
            BaseType::String { wide, max_len } => {
                let id = match (wide, max_len) {
                    (false, None) => 17,    // FIELD_TYPE_STRING
                    (true, None) => 18,     // FIELD_TYPE_WSTRING
                    (false, Some(_)) => 21, // FIELD_TYPE_BOUNDED_STRING
                    (true, Some(_)) => 22,  // FIELD_TYPE_BOUNDED_WSTRING
                };
                (id, max_len.unwrap_or(0) as u64, String::new())
            }
            BaseType::Message { package, name } => (1, 0, format!("{package}/msg/{name}")),
        };
        // FieldType.msg: arrays are value id + 48, bounded sequences + 96, unbounded + 144.
        let (offset, capacity) = match ty.array {
            ArrayKind::Single => (0, 0),
            ArrayKind::Fixed(n) => (48, n as u64),
            ArrayKind::Bounded(n) => (96, n as u64),
            ArrayKind::Unbounded => (144, 0),
        };
        FieldTypeDescription {
            type_id: value_id + offset,
            capacity,
            string_capacity,
            nested_type_name,
        }
    }
}

/// `FIELD_TYPE_*` id of a primitive, after rosidl's `.msg` → IDL mapping.
fn primitive_type_id(p: Primitive) -> u8 {
    match p {
        Primitive::Int8 => 2,
        // rosidl_adapter maps `.msg` char to IDL uint8, not to IDL char (13).
        Primitive::Uint8 | Primitive::Char => 3,
        Primitive::Int16 => 4,
        Primitive::Uint16 => 5,
        Primitive::Int32 => 6,
        Primitive::Uint32 => 7,
        Primitive::Int64 => 8,
        Primitive::Uint64 => 9,
        Primitive::Float32 => 10,
        Primitive::Float64 => 11,
        Primitive::Bool => 15,
        Primitive::Byte => 16,
    }
}

/// A field of a type description (`type_description_interfaces/msg/Field`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDescription {
    /// Field name.
    pub name: String,
    /// Field type.
    pub ty: FieldTypeDescription,
    /// Default value as written in the `.msg` file, empty if none. Not part of the hash (and
    /// the generator spells it as Python prints the parsed value, e.g. `(1, 2)` for `[1, 2]`).
    pub default_value: String,
}

/// One message type's own description (`type_description_interfaces/msg/IndividualTypeDescription`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndividualTypeDescription {
    /// `pkg/msg/Name`.
    pub type_name: String,
    /// Fields in declaration order; constants are not listed.
    pub fields: Vec<FieldDescription>,
}

impl IndividualTypeDescription {
    /// The description of a parsed `.msg` file (a message without fields gets rosidl's
    /// placeholder field, see [`EMPTY_STRUCT_FIELD`]).
    pub fn from_msg_def(def: &MsgDef) -> IndividualTypeDescription {
        let mut fields: Vec<FieldDescription> = def
            .fields
            .iter()
            .map(|f| FieldDescription {
                name: f.name.clone(),
                ty: FieldTypeDescription::from_field_type(&f.ty),
                default_value: f.default.clone().unwrap_or_default(),
            })
            .collect();
        if fields.is_empty() {
            fields.push(FieldDescription {
                name: EMPTY_STRUCT_FIELD.to_string(),
                ty: FieldTypeDescription::from_field_type(&FieldType {
                    base: BaseType::Primitive(Primitive::Uint8),
                    array: ArrayKind::Single,
                }),
                default_value: String::new(),
            });
        }
        IndividualTypeDescription {
            type_name: format!("{}/msg/{}", def.package, def.name),
            fields,
        }
    }

    fn write_hashable_json(&self, out: &mut String) {
        out.push_str("{\"type_name\": ");
        write_json_string(out, &self.type_name);
        out.push_str(", \"fields\": [");
        for (i, f) in self.fields.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            out.push_str("{\"name\": ");
            write_json_string(out, &f.name);
            let _ = write!(
                out,
                ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ",
                f.ty.type_id, f.ty.capacity, f.ty.string_capacity
            );
            write_json_string(out, &f.ty.nested_type_name);
            out.push_str("}}");
        }
        out.push_str("]}");
    }
}

/// A full type description (`type_description_interfaces/msg/TypeDescription`): the type and
/// every type it refers to, sorted by name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeDescription {
    /// The described type itself.
    pub type_description: IndividualTypeDescription,
    /// All message types reachable from its fields, each once, sorted by `type_name`.
    pub referenced_type_descriptions: Vec<IndividualTypeDescription>,
}

impl TypeDescription {
    /// The exact text that is hashed: the generator's `json.dumps` of the description without
    /// the default values.
    pub fn hashable_json(&self) -> String {
        let mut out = String::with_capacity(1024);
        out.push_str("{\"type_description\": ");
        self.type_description.write_hashable_json(&mut out);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, t) in self.referenced_type_descriptions.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            t.write_hashable_json(&mut out);
        }
        out.push_str("]}");
        out
    }

    /// The RIHS01 hash string, `RIHS01_` + 64 lower-case hex digits.
    pub fn hash(&self) -> String {
        let digest = Sha256::digest(self.hashable_json().as_bytes());
        let mut out = String::with_capacity(RIHS01_PREFIX.len() + 64);
        out.push_str(RIHS01_PREFIX);
        for b in digest {
            let _ = write!(out, "{b:02x}");
        }
        out
    }
}

/// The type description of a type this crate knows (`pkg/msg/Name` or `pkg/Name`).
pub fn type_description(type_name: &str) -> Result<TypeDescription, MsgError> {
    type_description_with(type_name, super::definition)
}

/// The type description of `type_name`, taking `.msg` texts from `lookup` (called with
/// `pkg/Name`; `None` = unknown), as [`super::schema::ros2msg_schema_with`] does.
pub fn type_description_with<'a>(
    type_name: &str,
    lookup: impl Fn(&str) -> Option<&'a str>,
) -> Result<TypeDescription, MsgError> {
    let (package, name) = split_type_name(type_name)?;
    let root_short = format!("{package}/{name}");
    let parse = |short: &str, depth: usize| -> Result<MsgDef, MsgError> {
        if depth > MAX_DEPTH {
            return Err(MsgError::TooDeep {
                type_name: root_short.clone(),
                max_depth: MAX_DEPTH,
            });
        }
        let text = lookup(short).ok_or_else(|| MsgError::UnknownType {
            type_name: short.to_string(),
        })?;
        MsgDef::parse(short, text)
    };
    let root = parse(&root_short, 0)?;
    // Every referenced type once, keyed by `pkg/msg/Name` so that the map is in the
    // generator's order (Python sorts the names as code points; these are ASCII).
    let mut referenced: BTreeMap<String, IndividualTypeDescription> = BTreeMap::new();
    let mut queue: Vec<(String, usize)> = root.dependencies().into_iter().map(|d| (d, 1)).collect();
    while let Some((short, depth)) = queue.pop() {
        let (p, n) = split_type_name(&short)?;
        let full = format!("{p}/msg/{n}");
        if referenced.contains_key(&full) {
            continue;
        }
        let def = parse(&short, depth)?;
        queue.extend(def.dependencies().into_iter().map(|d| (d, depth + 1)));
        referenced.insert(full, IndividualTypeDescription::from_msg_def(&def));
    }
    Ok(TypeDescription {
        type_description: IndividualTypeDescription::from_msg_def(&root),
        referenced_type_descriptions: referenced.into_values().collect(),
    })
}

/// The RIHS01 type hash of a type this crate knows (`pkg/msg/Name` or `pkg/Name`), e.g.
/// `RIHS01_f49f…` for `std_msgs/msg/Header`.
pub fn type_hash(type_name: &str) -> Result<String, MsgError> {
    Ok(type_description(type_name)?.hash())
}

/// The RIHS01 type hash of `type_name`, taking `.msg` texts from `lookup` (see
/// [`type_description_with`]).
pub fn type_hash_with<'a>(
    type_name: &str,
    lookup: impl Fn(&str) -> Option<&'a str>,
) -> Result<String, MsgError> {
    Ok(type_description_with(type_name, lookup)?.hash())
}

/// The RIHS01 type hash of `type_name` from its full `ros2msg` schema (as in an MCAP Schema
/// record: root text, then `====…` / `MSG: pkg/Name` blocks). Types that the schema lacks
/// are taken from this crate's definitions.
pub fn type_hash_from_ros2msg(type_name: &str, schema: &str) -> Result<String, MsgError> {
    let (package, name) = split_type_name(type_name)?;
    let root = format!("{package}/{name}");
    let blocks = split_ros2msg(&root, schema);
    type_hash_with(&root, |short| {
        blocks
            .iter()
            .find(|(n, _)| n == short)
            .map(|(_, text)| text.as_str())
            .or_else(|| super::definition(short))
    })
}

/// Splits a `ros2msg` schema into (`pkg/Name`, `.msg` text) pairs, the root (named `root`)
/// first. `MSG:` lines may name `pkg/Name` or `pkg/msg/Name`.
fn split_ros2msg(root: &str, schema: &str) -> Vec<(String, String)> {
    let mut blocks = vec![(root.to_string(), String::new())];
    let mut lines = schema.lines().peekable();
    while let Some(line) = lines.next() {
        if line.trim_end() == SEPARATOR {
            if let Some(name) = lines.peek().and_then(|l| l.strip_prefix("MSG: ")) {
                let name = super::short_type_name(name.trim());
                lines.next();
                blocks.push((name, String::new()));
                continue;
            }
        }
        let text = &mut blocks.last_mut().expect("root block").1;
        text.push_str(line);
        text.push('\n');
    }
    blocks
}

/// Writes `s` as a JSON string the way Python's `json.dumps(ensure_ascii=True)` does.
fn write_json_string(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{08}' => out.push_str("\\b"),
            '\u{0c}' => out.push_str("\\f"),
            ' '..='~' => out.push(c),
            _ => {
                let mut units = [0u16; 2];
                for u in c.encode_utf16(&mut units) {
                    let _ = write!(out, "\\u{u:04x}");
                }
            }
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_strings_escape_like_python() {
        let mut out = String::new();
        write_json_string(&mut out, "a\"b\\c\nd\te\u{1}é😀~");
        // json.dumps('a"b\\c\nd\te\x01é😀~')
        assert_eq!(out, r#""a\"b\\c\nd\te\u0001\u00e9\ud83d\ude00~""#);
    }

    #[test]
    fn ros2msg_blocks() {
        let schema = format!(
            "int32 a\n\n{SEPARATOR}\nMSG: pkg_a/B\nfloat64 x\n{SEPARATOR}\nMSG: pkg_a/msg/C\nbool c"
        );
        let blocks = split_ros2msg("pkg_a/A", &schema);
        let names: Vec<&str> = blocks.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["pkg_a/A", "pkg_a/B", "pkg_a/C"]);
        assert_eq!(blocks[0].1, "int32 a\n\n");
        assert_eq!(blocks[1].1, "float64 x\n");
        assert_eq!(blocks[2].1, "bool c\n");
    }
}
