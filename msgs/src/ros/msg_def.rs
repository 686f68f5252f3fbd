//! A parser for ROS 2 `.msg` definitions (the `rosidl_adapter` dialect).
//!
//! It understands what `rosidl` accepts in message files: primitive, string (optionally
//! bounded, `string<=N`) and message field types, written relative (`Vector3`, resolved in the
//! message's own package) or absolute (`geometry_msgs/Vector3`, also `geometry_msgs/msg/Vector3`);
//! unbounded (`T[]`), bounded (`T[<=N]`) and fixed (`T[N]`) arrays; default values; constants
//! (`TYPE NAME=VALUE`); `#` comments, whole-line or trailing. It checks names the way rosidl
//! does, so a file that parses here has valid type, field and constant names.
//!
//! The tests use it to prove that the Rust types agree with the `.msg` files; the bags crate
//! reuses it for schemas.

use std::collections::BTreeSet;
use std::fmt;

use crate::MsgError;

/// A primitive ROS 2 field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// `bool`
    Bool,
    /// `byte` (IDL `octet`; a `u8` on the wire)
    Byte,
    /// `char` (a `u8` in ROS 2, unlike IDL `char`)
    Char,
    /// `float32`
    Float32,
    /// `float64`
    Float64,
    /// `int8`
    Int8,
    /// `uint8`
    Uint8,
    /// `int16`
    Int16,
    /// `uint16`
    Uint16,
    /// `int32`
    Int32,
    /// `uint32`
    Uint32,
    /// `int64`
    Int64,
    /// `uint64`
    Uint64,
}

impl Primitive {
    /// All primitives, for look-ups.
    pub const ALL: [Primitive; 13] = [
        Primitive::Bool,
        Primitive::Byte,
        Primitive::Char,
        Primitive::Float32,
        Primitive::Float64,
        Primitive::Int8,
        Primitive::Uint8,
        Primitive::Int16,
        Primitive::Uint16,
        Primitive::Int32,
        Primitive::Uint32,
        Primitive::Int64,
        Primitive::Uint64,
    ];

    /// The `.msg` spelling.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Bool => "bool",
            Primitive::Byte => "byte",
            Primitive::Char => "char",
            Primitive::Float32 => "float32",
            Primitive::Float64 => "float64",
            Primitive::Int8 => "int8",
            Primitive::Uint8 => "uint8",
            Primitive::Int16 => "int16",
            Primitive::Uint16 => "uint16",
            Primitive::Int32 => "int32",
            Primitive::Uint32 => "uint32",
            Primitive::Int64 => "int64",
            Primitive::Uint64 => "uint64",
        }
    }

    /// Parses the `.msg` spelling.
    pub fn from_name(name: &str) -> Option<Primitive> {
        Primitive::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Size on the wire in bytes, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool
            | Primitive::Byte
            | Primitive::Char
            | Primitive::Int8
            | Primitive::Uint8 => 1,
            Primitive::Int16 | Primitive::Uint16 => 2,
            Primitive::Float32 | Primitive::Int32 | Primitive::Uint32 => 4,
            Primitive::Float64 | Primitive::Int64 | Primitive::Uint64 => 8,
        }
    }

    /// Checks that `value` is a valid literal of this type (used for constants).
    fn check_literal(self, value: &str) -> Result<(), String> {
        let ok = match self {
            Primitive::Bool => matches!(value, "true" | "false" | "True" | "False" | "1" | "0"),
            Primitive::Float32 | Primitive::Float64 => value.parse::<f64>().is_ok(),
            Primitive::Byte | Primitive::Char | Primitive::Uint8 => value.parse::<u8>().is_ok(),
            Primitive::Int8 => value.parse::<i8>().is_ok(),
            Primitive::Int16 => value.parse::<i16>().is_ok(),
            Primitive::Uint16 => value.parse::<u16>().is_ok(),
            Primitive::Int32 => value.parse::<i32>().is_ok(),
            Primitive::Uint32 => value.parse::<u32>().is_ok(),
            Primitive::Int64 => value.parse::<i64>().is_ok(),
            Primitive::Uint64 => value.parse::<u64>().is_ok(),
        };
        if ok {
            Ok(())
        } else {
            Err(format!("{value:?} is not a valid {} value", self.name()))
        }
    }
}

/// The element type of a field, without the array part.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum BaseType {
    /// A primitive number, bool, byte or char.
    Primitive(Primitive),
    /// `string` / `wstring`, optionally bounded (`string<=N`).
    String {
        /// `wstring` rather than `string`.
        wide: bool,
        /// Upper bound on the length, if any.
        max_len: Option<usize>,
    },
    /// Another message, always resolved to its package.
    Message {
        /// Package name, e.g. `geometry_msgs`.
        package: String,
        /// Message name, e.g. `Vector3`.
        name: String,
    },
}

impl fmt::Display for BaseType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BaseType::Primitive(p) => f.write_str(p.name()),
            BaseType::String { wide, max_len } => {
                f.write_str(if *wide { "wstring" } else { "string" })?;
                match max_len {
                    Some(n) => write!(f, "<={n}"),
                    None => Ok(()),
                }
            }
            BaseType::Message { package, name } => write!(f, "{package}/{name}"),
        }
    }
}

/// Whether and how a field is an array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ArrayKind {
    /// A single value.
    Single,
    /// `T[]`: a sequence of any length (CDR: u32 count, then the elements).
    Unbounded,
    /// `T[<=N]`: a sequence of at most N elements (same CDR as unbounded).
    Bounded(usize),
    /// `T[N]`: exactly N elements (CDR: the elements only, no count).
    Fixed(usize),
}

/// A complete field type: element type and array kind.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FieldType {
    /// Element type.
    pub base: BaseType,
    /// Array part.
    pub array: ArrayKind,
}

impl fmt::Display for FieldType {
    /// The canonical spelling: message types with their package (`geometry_msgs/Vector3`),
    /// arrays as in `.msg` (`diagnostic_msgs/KeyValue[]`, `float64[3]`, `int8[<=4]`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.base)?;
        match self.array {
            ArrayKind::Single => Ok(()),
            ArrayKind::Unbounded => f.write_str("[]"),
            ArrayKind::Bounded(n) => write!(f, "[<={n}]"),
            ArrayKind::Fixed(n) => write!(f, "[{n}]"),
        }
    }
}

/// A field of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Field name (lower case with underscores).
    pub name: String,
    /// Field type.
    pub ty: FieldType,
    /// Default value as written, if any (`float64 x 1.0`).
    pub default: Option<String>,
    /// Comment lines directly above the field and its trailing comment, joined by newlines.
    pub comment: String,
}

/// A constant of a message (`uint8 VIBRATION_OFF=0`).
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    /// Constant name (upper case with underscores).
    pub name: String,
    /// Constant type: a primitive or a string, never an array.
    pub ty: BaseType,
    /// Value as written (string constants keep their quotes).
    pub value: String,
    /// Comment lines directly above the constant and its trailing comment.
    pub comment: String,
}

/// A parsed `.msg` file.
#[derive(Debug, Clone, PartialEq)]
pub struct MsgDef {
    /// Package of the message, e.g. `harvester_msgs`.
    pub package: String,
    /// Name of the message, e.g. `PlcStatus`.
    pub name: String,
    /// Fields in declaration order (= CDR order).
    pub fields: Vec<Field>,
    /// Constants in declaration order.
    pub constants: Vec<Constant>,
}

impl MsgDef {
    /// Parses the `.msg` text of `type_name` (`pkg/Name` or `pkg/msg/Name`; the package
    /// resolves relative field types).
    pub fn parse(type_name: &str, text: &str) -> Result<MsgDef, MsgError> {
        let (package, name) = split_type_name(type_name)?;
        let short = format!("{package}/{name}");
        let mut def = MsgDef {
            package: package.to_string(),
            name: name.to_string(),
            fields: Vec::new(),
            constants: Vec::new(),
        };
        let mut pending_comment: Vec<&str> = Vec::new();
        for (index, raw_line) in text.lines().enumerate() {
            let err = |reason: String| MsgError::MsgSyntax {
                type_name: short.clone(),
                line: index + 1,
                reason,
            };
            let (code, comment) = split_comment(raw_line);
            let code = code.trim();
            if code.is_empty() {
                match comment {
                    Some(c) => pending_comment.push(c.trim()),
                    // A blank line ends the comment block that documents the next element.
                    None => pending_comment.clear(),
                }
                continue;
            }
            let mut doc = std::mem::take(&mut pending_comment);
            if let Some(c) = comment {
                doc.push(c.trim());
            }
            let doc = doc.join("\n");
            let (type_token, rest) = split_first_token(code);
            let rest = rest.trim_start();
            if rest.is_empty() {
                return Err(err(format!("{code:?} has a type but no name")));
            }
            // rosidl decides field vs constant by the first '=' after the type.
            if let Some(eq) = rest.find('=') {
                let cname = rest[..eq].trim_end();
                let value = rest[eq + 1..].trim_start();
                let ty = parse_field_type(type_token, package).map_err(err)?;
                if ty.array != ArrayKind::Single {
                    return Err(err(format!("constant {cname} cannot be an array")));
                }
                if matches!(ty.base, BaseType::Message { .. }) {
                    return Err(err(format!(
                        "constant {cname} must have a primitive or string type"
                    )));
                }
                if !is_valid_constant_name(cname) {
                    return Err(err(format!(
                        "invalid constant name {cname:?} (upper case letters, digits and single underscores, starting with a letter)"
                    )));
                }
                if value.is_empty() {
                    return Err(err(format!("constant {cname} has no value")));
                }
                if let BaseType::Primitive(p) = ty.base {
                    p.check_literal(value).map_err(err)?;
                }
                if def.constants.iter().any(|c| c.name == cname) {
                    return Err(err(format!("constant {cname} defined twice")));
                }
                def.constants.push(Constant {
                    name: cname.to_string(),
                    ty: ty.base,
                    value: value.to_string(),
                    comment: doc,
                });
            } else {
                let (fname, default) = split_first_token(rest);
                let default = default.trim();
                let ty = parse_field_type(type_token, package).map_err(err)?;
                if !is_valid_field_name(fname) {
                    return Err(err(format!(
                        "invalid field name {fname:?} (lower case letters, digits and single underscores, starting with a letter, not ending with '_')"
                    )));
                }
                if def.fields.iter().any(|f| f.name == fname) {
                    return Err(err(format!("field {fname} defined twice")));
                }
                def.fields.push(Field {
                    name: fname.to_string(),
                    ty,
                    default: (!default.is_empty()).then(|| default.to_string()),
                    comment: doc,
                });
            }
        }
        Ok(def)
    }

    /// `pkg/Name` of this message.
    pub fn short_name(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }

    /// The message types the fields refer to (`pkg/Name`), sorted and without duplicates, as
    /// rosbag2 collects them for a schema.
    pub fn dependencies(&self) -> BTreeSet<String> {
        self.fields
            .iter()
            .filter_map(|f| match &f.ty.base {
                BaseType::Message { package, name } => Some(format!("{package}/{name}")),
                _ => None,
            })
            .collect()
    }

    /// The fields as (name, canonical type) pairs, the form of [`crate::RosMessage::FIELDS`].
    pub fn field_signature(&self) -> Vec<(String, String)> {
        self.fields
            .iter()
            .map(|f| (f.name.clone(), f.ty.to_string()))
            .collect()
    }

    /// Finds a constant by name.
    pub fn constant(&self, name: &str) -> Option<&Constant> {
        self.constants.iter().find(|c| c.name == name)
    }
}

/// Splits `pkg/Name` or `pkg/msg/Name` into package and name, checking both.
pub fn split_type_name(type_name: &str) -> Result<(&str, &str), MsgError> {
    let unknown = || MsgError::UnknownType {
        type_name: type_name.to_string(),
    };
    let parts: Vec<&str> = type_name.split('/').collect();
    let (package, name) = match parts.as_slice() {
        [p, n] => (*p, *n),
        [p, "msg", n] => (*p, *n),
        _ => return Err(unknown()),
    };
    if is_valid_package_name(package) && is_valid_message_name(name) {
        Ok((package, name))
    } else {
        Err(unknown())
    }
}

/// Splits a line at the first `#` outside a quoted string: (code, comment without the `#`).
fn split_comment(line: &str) -> (&str, Option<&str>) {
    let mut quote: Option<char> = None;
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), _) if c == q => quote = None,
            (None, '#') => return (&line[..i], Some(line[i + 1..].trim_start_matches('#'))),
            _ => {}
        }
    }
    (line, None)
}

/// Splits off the first whitespace-separated token (rosidl turns tabs into spaces first).
fn split_first_token(s: &str) -> (&str, &str) {
    match s.find(char::is_whitespace) {
        Some(i) => (&s[..i], &s[i..]),
        None => (s, ""),
    }
}

/// Parses a type token such as `float64`, `string<=10`, `Vector3[]`, `pkg/Name[<=4]`.
fn parse_field_type(token: &str, package_context: &str) -> Result<FieldType, String> {
    let (base_token, array) = match token.find('[') {
        None => (token, ArrayKind::Single),
        Some(open) => {
            let inner = token[open + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("type {token:?}: array brackets not closed at the end"))?;
            let array = if inner.is_empty() {
                ArrayKind::Unbounded
            } else if let Some(n) = inner.strip_prefix("<=") {
                ArrayKind::Bounded(parse_size(n).map_err(|e| format!("type {token:?}: {e}"))?)
            } else {
                ArrayKind::Fixed(parse_size(inner).map_err(|e| format!("type {token:?}: {e}"))?)
            };
            (&token[..open], array)
        }
    };
    let base = if let Some(p) = Primitive::from_name(base_token) {
        BaseType::Primitive(p)
    } else if let Some(bound) = string_bound(base_token, "wstring") {
        BaseType::String {
            wide: true,
            max_len: bound.map_err(|e| format!("type {token:?}: {e}"))?,
        }
    } else if let Some(bound) = string_bound(base_token, "string") {
        BaseType::String {
            wide: false,
            max_len: bound.map_err(|e| format!("type {token:?}: {e}"))?,
        }
    } else {
        let (package, name) = match base_token.split('/').collect::<Vec<_>>().as_slice() {
            [n] => (package_context, *n),
            [p, n] | [p, "msg", n] => (*p, *n),
            _ => return Err(format!("{base_token:?} is not a valid type")),
        };
        if !is_valid_package_name(package) || !is_valid_message_name(name) {
            return Err(format!(
                "{base_token:?} is neither a primitive type nor a valid message type (pkg/Name, Name in CamelCase)"
            ));
        }
        BaseType::Message {
            package: package.to_string(),
            name: name.to_string(),
        }
    };
    Ok(FieldType { base, array })
}

/// `string` → Some(Ok(None)), `string<=N` → Some(Ok(Some(N))), anything else → None.
fn string_bound(token: &str, keyword: &str) -> Option<Result<Option<usize>, String>> {
    let rest = token.strip_prefix(keyword)?;
    if rest.is_empty() {
        return Some(Ok(None));
    }
    let n = rest.strip_prefix("<=")?;
    Some(parse_size(n).map(Some))
}

/// A positive array or string bound.
fn parse_size(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err(format!("{s:?} is not a positive size")),
    }
}

/// rosidl's rule for field names: `^(?!.*__)(?!.*_$)[a-z][a-z0-9_]*$`.
pub fn is_valid_field_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some('a'..='z'))
        && chars.all(|c| matches!(c, 'a'..='z' | '0'..='9' | '_'))
        && !name.contains("__")
        && !name.ends_with('_')
}

/// rosidl's rule for package names (same as for field names).
pub fn is_valid_package_name(name: &str) -> bool {
    is_valid_field_name(name)
}

/// rosidl's rule for message names: `^[A-Z][A-Za-z0-9]*$`.
pub fn is_valid_message_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some('A'..='Z')) && chars.all(|c| c.is_ascii_alphanumeric())
}

/// rosidl's rule for constant names: `^[A-Z]([A-Z0-9_]?[A-Z0-9]+)*$`.
pub fn is_valid_constant_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some('A'..='Z'))
        && chars.all(|c| matches!(c, 'A'..='Z' | '0'..='9' | '_'))
        && !name.contains("__")
        && !name.ends_with('_')
}

/// Words that rosidl accepts as names but that break a generated language binding or the IDL
/// step (`.msg` → `.idl` → C, C++, Python): IDL keywords (case-insensitive, as IDL compares
/// identifiers), C++ and Python keywords, and Rust keywords (bindings would need `r#`).
pub fn is_reserved_name(name: &str) -> bool {
    const IDL: &[&str] = &[
        "abstract",
        "alias",
        "any",
        "attribute",
        "bitfield",
        "bitmask",
        "bitset",
        "boolean",
        "case",
        "char",
        "component",
        "connector",
        "const",
        "consumes",
        "context",
        "custom",
        "default",
        "double",
        "emits",
        "enum",
        "eventtype",
        "exception",
        "factory",
        "false",
        "finder",
        "fixed",
        "float",
        "getraises",
        "getter",
        "home",
        "import",
        "in",
        "inout",
        "int16",
        "int32",
        "int64",
        "int8",
        "interface",
        "local",
        "long",
        "manages",
        "map",
        "mirrorport",
        "module",
        "multiple",
        "native",
        "object",
        "octet",
        "oneway",
        "out",
        "port",
        "porttype",
        "primarykey",
        "private",
        "provides",
        "public",
        "publishes",
        "raises",
        "readonly",
        "sequence",
        "setraises",
        "setter",
        "short",
        "string",
        "struct",
        "supports",
        "switch",
        "true",
        "truncatable",
        "typedef",
        "typeid",
        "typename",
        "typeprefix",
        "uint16",
        "uint32",
        "uint64",
        "uint8",
        "union",
        "unsigned",
        "uses",
        "valuebase",
        "valuetype",
        "void",
        "wchar",
        "wstring",
    ];
    const CPP: &[&str] = &[
        "alignas",
        "alignof",
        "and",
        "and_eq",
        "asm",
        "auto",
        "bitand",
        "bitor",
        "bool",
        "break",
        "case",
        "catch",
        "char",
        "char16_t",
        "char32_t",
        "char8_t",
        "class",
        "co_await",
        "co_return",
        "co_yield",
        "compl",
        "concept",
        "const",
        "const_cast",
        "consteval",
        "constexpr",
        "constinit",
        "continue",
        "decltype",
        "default",
        "delete",
        "do",
        "double",
        "dynamic_cast",
        "else",
        "enum",
        "explicit",
        "export",
        "extern",
        "false",
        "float",
        "for",
        "friend",
        "goto",
        "if",
        "inline",
        "int",
        "long",
        "mutable",
        "namespace",
        "new",
        "noexcept",
        "not",
        "not_eq",
        "nullptr",
        "operator",
        "or",
        "or_eq",
        "private",
        "protected",
        "public",
        "register",
        "reinterpret_cast",
        "requires",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "static_assert",
        "static_cast",
        "struct",
        "switch",
        "template",
        "this",
        "thread_local",
        "throw",
        "true",
        "try",
        "typedef",
        "typeid",
        "typename",
        "union",
        "unsigned",
        "using",
        "virtual",
        "void",
        "volatile",
        "wchar_t",
        "while",
        "xor",
        "xor_eq",
    ];
    const PYTHON: &[&str] = &[
        "and", "as", "assert", "async", "await", "break", "class", "continue", "def", "del",
        "elif", "else", "except", "false", "finally", "for", "from", "global", "if", "import",
        "in", "is", "lambda", "none", "nonlocal", "not", "or", "pass", "raise", "return", "true",
        "try", "while", "with", "yield",
    ];
    const RUST: &[&str] = &[
        "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "crate",
        "do", "dyn", "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl",
        "in", "let", "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub",
        "ref", "return", "self", "static", "struct", "super", "trait", "true", "try", "type",
        "typeof", "unsafe", "unsized", "use", "virtual", "where", "while", "yield",
    ];
    let lower = name.to_ascii_lowercase();
    [IDL, CPP, PYTHON, RUST]
        .iter()
        .any(|list| list.contains(&lower.as_str()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<MsgDef, MsgError> {
        MsgDef::parse("test_msgs/msg/Probe", text)
    }

    #[test]
    fn fields_arrays_constants_comments() {
        let def = parse(
            "# file comment\n\n\
             # the level\n\
             byte OK=0 # fine\n\
             string NAME=\"a # not a comment\"\n\
             int32 sec\n\
             Vector3  force   # trailing\n\
             geometry_msgs/msg/Point[] points\n\
             pkg_a/Thing[<=4] things\n\
             float64[3] xyz 0.0\n\
             string<=8[<=2] names\n\
             \tuint8\tflags\n",
        )
        .unwrap();
        assert_eq!(def.package, "test_msgs");
        assert_eq!(def.name, "Probe");
        let sig: Vec<(String, String)> = def.field_signature();
        let expect = [
            ("sec", "int32"),
            ("force", "test_msgs/Vector3"),
            ("points", "geometry_msgs/Point[]"),
            ("things", "pkg_a/Thing[<=4]"),
            ("xyz", "float64[3]"),
            ("names", "string<=8[<=2]"),
            ("flags", "uint8"),
        ];
        assert_eq!(sig.len(), expect.len());
        for ((n, t), (en, et)) in sig.iter().zip(expect) {
            assert_eq!((n.as_str(), t.as_str()), (en, et));
        }
        assert_eq!(def.fields[1].comment, "trailing");
        assert_eq!(def.fields[4].default.as_deref(), Some("0.0"));
        assert_eq!(def.constants.len(), 2);
        assert_eq!(def.constants[0].name, "OK");
        assert_eq!(def.constants[0].ty, BaseType::Primitive(Primitive::Byte));
        assert_eq!(def.constants[0].value, "0");
        assert_eq!(def.constants[0].comment, "the level\nfine");
        assert_eq!(def.constants[1].value, "\"a # not a comment\"");
        let deps: Vec<String> = def.dependencies().into_iter().collect();
        assert_eq!(
            deps,
            ["geometry_msgs/Point", "pkg_a/Thing", "test_msgs/Vector3"]
        );
    }

    #[test]
    fn rejects_what_rosidl_rejects() {
        for bad in [
            "float64 Speed",
            "float64 speed_",
            "float64 two__under",
            "float64 1st",
            "float65 x",
            "vector3 x",
            "float64[0] x",
            "float64[ x",
            "float64[-1] x",
            "string<=0 s",
            "float64",
            "uint8 lower=1",
            "uint8 A=300",
            "uint8[] A=1",
            "geometry_msgs/Vector3 V=1",
            "float64 x\nfloat64 x",
            "bool B=maybe",
            "a/b/c/D x",
        ] {
            assert!(parse(bad).is_err(), "{bad:?} should not parse");
        }
        let e = parse("float64 ok\nint32 Bad").unwrap_err();
        assert!(matches!(e, MsgError::MsgSyntax { line: 2, .. }), "{e}");
    }

    #[test]
    fn type_names() {
        assert_eq!(split_type_name("a_b/msg/C1").unwrap(), ("a_b", "C1"));
        assert_eq!(split_type_name("a_b/C1").unwrap(), ("a_b", "C1"));
        for bad in ["C", "a/b", "A/C", "a/srv/C", "a//C", ""] {
            assert!(split_type_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn reserved_names() {
        for w in ["sequence", "class", "from", "type", "Module", "string"] {
            assert!(is_reserved_name(w), "{w}");
        }
        for w in [
            "sequence_number",
            "draught_force_n",
            "label",
            "source",
            "soil",
        ] {
            assert!(!is_reserved_name(w), "{w}");
        }
    }
}
