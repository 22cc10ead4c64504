//! Strict JSON for the files a user writes (model files, parameter sets, presets), and the one
//! way every error quotes what the user wrote.
//!
//! [`parse_strict`] reads JSON like `serde_json::from_str` but refuses a key that appears twice in
//! one object (`serde_json` keeps the last silently): the error names the key by its full path
//! (`physical.k_a`, `a`) and the line and column of the second occurrence.
//!
//! [`quote`] shortens a text taken from a file or a flag to [`QUOTE_MAX_CHARS`] characters with an
//! ellipsis, so that an error about a 10 MB header name is still one short line.
//!
//! [`check_input_kind`] and [`read_text_file`] refuse, before reading a byte, what is not a
//! regular file or a pipe (a folder, a device such as `/dev/zero`, a socket), and
//! [`read_text_file`] reads at most a given number of bytes, so that no input can make a reader
//! ask for unbounded memory.

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};
use std::fmt;
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// The largest JSON file read (model files, parameter sets, presets): 1 GiB, room for a dense
/// model of several thousand states written pretty-printed.
pub const MAX_JSON_BYTES: u64 = 1 << 30;

/// Why an input file cannot be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FileError {
    /// It cannot be opened or read (the OS's message).
    Io(String),
    /// It is a folder, a device or a socket: what it is.
    NotAFile(&'static str),
    /// It is longer than the limit (bytes).
    TooLarge {
        /// The limit in bytes.
        limit: u64,
    },
    /// It is not UTF-8 text.
    NotText,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FileError::Io(m) => f.write_str(m),
            FileError::NotAFile(what) => write!(f, "{what}, not a file (expected a regular file or a pipe)"),
            FileError::TooLarge { limit } => {
                write!(f, "longer than the {} MiB a file of this kind may have", limit >> 20)
            }
            FileError::NotText => f.write_str("not UTF-8 text"),
        }
    }
}

impl std::error::Error for FileError {}

/// Refuses an opened input that is not a regular file or a pipe (FIFO): a folder, a character or
/// block device (`/dev/zero`, `/dev/sda`), a socket.
pub fn check_input_kind(file: &File) -> Result<(), FileError> {
    check_metadata_kind(&file.metadata().map_err(|e| FileError::Io(e.to_string()))?)
}

/// [`check_input_kind`] of a path's metadata (`std::fs::metadata`, which does not open it: opening
/// a pipe waits for its writer).
pub fn check_metadata_kind(meta: &std::fs::Metadata) -> Result<(), FileError> {
    let kind = meta.file_type();
    if kind.is_file() {
        return Ok(());
    }
    if kind.is_dir() {
        return Err(FileError::NotAFile("a folder"));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return Ok(());
        }
        if kind.is_char_device() {
            return Err(FileError::NotAFile("a character device"));
        }
        if kind.is_block_device() {
            return Err(FileError::NotAFile("a block device"));
        }
        if kind.is_socket() {
            return Err(FileError::NotAFile("a socket"));
        }
    }
    Err(FileError::NotAFile("not a regular file"))
}

/// Reads a text file of at most `max_bytes` bytes: a regular file or a pipe (see
/// [`check_input_kind`]), refused without reading it when its size is known to be too large, and
/// after `max_bytes + 1` bytes when it is a pipe.
pub fn read_text_file(path: &Path, max_bytes: u64) -> Result<String, FileError> {
    let file = File::open(path).map_err(|e| FileError::Io(e.to_string()))?;
    check_input_kind(&file)?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len > max_bytes {
        return Err(FileError::TooLarge { limit: max_bytes });
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(max_bytes + 1).read_to_end(&mut bytes).map_err(|e| FileError::Io(e.to_string()))?;
    if bytes.len() as u64 > max_bytes {
        return Err(FileError::TooLarge { limit: max_bytes });
    }
    String::from_utf8(bytes).map_err(|_| FileError::NotText)
}

/// The most characters of user text an error message quotes.
pub const QUOTE_MAX_CHARS: usize = 80;

/// `text` as an error should quote it: at most [`QUOTE_MAX_CHARS`] characters, a longer text cut
/// with `…` and its full length in characters; line breaks and other control characters escaped,
/// so the message stays one line.
pub fn quote(text: &str) -> String {
    let mut out = String::new();
    for (count, c) in text.chars().enumerate() {
        if count == QUOTE_MAX_CHARS {
            let total = text.chars().count();
            out.push_str(&format!("… ({total} characters)"));
            return out;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// A JSON parse error: the message (with the key's path where it is a duplicate) and its position.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JsonError {
    /// What is wrong, without the position.
    pub message: String,
    /// 1-based line of the error (0 when unknown).
    pub line: usize,
    /// 1-based column of the error (0 when unknown).
    pub column: usize,
}

impl fmt::Display for JsonError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid JSON at line {}, column {}: {}", self.line, self.column, self.message)
    }
}

impl std::error::Error for JsonError {}

/// Parses `text` as JSON, refusing duplicate keys (see the module documentation).
pub fn parse_strict(text: &str) -> Result<Value, JsonError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = StrictValue { path: String::new() }.deserialize(&mut de).and_then(|v| de.end().map(|()| v));
    value.map_err(|e| {
        let full = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
        JsonError { message, line: e.line(), column: e.column() }
    })
}

/// A JSON value at `path` (empty at the top level).
struct StrictValue {
    path: String,
}

impl StrictValue {
    fn child(&self, key: &str) -> String {
        if self.path.is_empty() { key.to_string() } else { format!("{}.{key}", self.path) }
    }
}

impl<'de> DeserializeSeed<'de> for StrictValue {
    type Value = Value;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for StrictValue {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_string()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        self.deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(v) =
            seq.next_element_seed(StrictValue { path: format!("{}[{}]", self.path, items.len()) })?
        {
            items.push(v);
        }
        Ok(Value::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut obj = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let path = self.child(&key);
            if obj.contains_key(&key) {
                return Err(de::Error::custom(format!(
                    "key `{}` appears twice; each key may be given once",
                    quote(&path)
                )));
            }
            let v = map.next_value_seed(StrictValue { path })?;
            obj.insert(key, v);
        }
        Ok(Value::Object(obj))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_like_serde_json() {
        let text =
            r#"{"a": [[1, -2.5e-3], []], "b": {"c": null, "d": "x"}, "e": true, "f": 18446744073709551615}"#;
        assert_eq!(parse_strict(text).unwrap(), serde_json::from_str::<Value>(text).unwrap());
    }

    #[test]
    fn a_duplicate_key_is_named_by_its_path() {
        let e = parse_strict("{\"a\": 1,\n \"a\": 2, \"b\": 3}").unwrap_err();
        assert!(e.message.contains("key `a` appears twice"), "{e}");
        assert_eq!(e.line, 2);
        let e = parse_strict(r#"{"physical": {"k_a": 1, "k_a": 2}}"#).unwrap_err();
        assert!(e.message.contains("key `physical.k_a`"), "{e}");
        let e = parse_strict(r#"[{"x": 1}, {"y": 1, "y": 2}]"#).unwrap_err();
        assert!(e.message.contains("key `[1].y`"), "{e}");
        // The same key in different objects is fine.
        assert!(parse_strict(r#"{"p": {"k": 1}, "q": {"k": 2}}"#).is_ok());
        assert!(parse_strict("{} x").is_err());
    }

    #[test]
    fn quotes_are_short_and_one_line() {
        assert_eq!(quote("u1"), "u1");
        let long = "x".repeat(10_000_000);
        let q = quote(&long);
        assert!(q.chars().count() < QUOTE_MAX_CHARS + 30, "{}", q.len());
        assert!(q.ends_with("… (10000000 characters)"), "{q}");
        assert_eq!(quote("a\nb"), "a\\nb");
    }

    #[test]
    fn devices_and_folders_are_refused_and_sizes_capped() {
        let dir = std::env::temp_dir().join(format!("lti-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(read_text_file(&dir, 10), Err(FileError::NotAFile("a folder")));
        if Path::new("/dev/zero").exists() {
            assert_eq!(
                read_text_file(Path::new("/dev/zero"), 10),
                Err(FileError::NotAFile("a character device"))
            );
        }
        let f = dir.join("f.json");
        std::fs::write(&f, "{}\n").unwrap();
        assert_eq!(read_text_file(&f, 3).unwrap(), "{}\n");
        assert_eq!(read_text_file(&f, 2), Err(FileError::TooLarge { limit: 2 }));
        std::fs::write(&f, b"\xff").unwrap();
        assert_eq!(read_text_file(&f, 2), Err(FileError::NotText));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
