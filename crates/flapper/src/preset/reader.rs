//! A strict reader of the preset's JSON: every value is looked up by a dotted path, checked, and
//! every key not consumed is reported as unknown. Errors name the file and the path.

use crate::error::{Error, Result};
use serde_json::{Map, Value};
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};

/// The admissible range of a number.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bound {
    /// `> 0`.
    Positive,
    /// `>= 0`.
    NonNegative,
    /// Within `[lo, hi]`.
    Within(f64, f64),
    /// A whole number within `[lo, hi]` (a seed, a count: `1.5` is refused, not rounded).
    Integer(f64, f64),
    /// Any finite number.
    Finite,
}

/// Reads one JSON object, remembering which keys were used.
pub(crate) struct ObjectReader<'a> {
    pub source_name: &'a str,
    pub path: String,
    pub map: &'a Map<String, Value>,
    used: RefCell<BTreeSet<String>>,
    pub sources: &'a RefCell<BTreeMap<String, String>>,
}

impl<'a> ObjectReader<'a> {
    pub fn new(
        source_name: &'a str,
        path: String,
        value: &'a Value,
        sources: &'a RefCell<BTreeMap<String, String>>,
    ) -> Result<Self> {
        let map = value.as_object().ok_or_else(|| Error::Parameter {
            source_name: source_name.to_string(),
            path: if path.is_empty() { "(top level)".into() } else { path.clone() },
            reason: format!("expected a JSON object, got {}", type_name(value)),
        })?;
        Ok(ObjectReader { source_name, path, map, used: RefCell::new(BTreeSet::new()), sources })
    }

    fn full(&self, key: &str) -> String {
        if self.path.is_empty() { key.to_string() } else { format!("{}.{}", self.path, key) }
    }

    pub fn error(&self, key: &str, reason: impl Into<String>) -> Error {
        Error::Parameter {
            source_name: self.source_name.to_string(),
            path: self.full(key),
            reason: reason.into(),
        }
    }

    /// Marks a key as known without reading it (it belongs to another crate).
    pub fn skip(&self, key: &str) {
        self.used.borrow_mut().insert(key.to_string());
    }

    pub fn get(&self, key: &str) -> Option<&'a Value> {
        self.used.borrow_mut().insert(key.to_string());
        self.map.get(key).filter(|v| !v.is_null())
    }

    pub fn has(&self, key: &str) -> bool {
        self.map.get(key).is_some_and(|v| !v.is_null())
    }

    /// A sub-object, or `None` when absent or `null`.
    pub fn object(&self, key: &str) -> Result<Option<ObjectReader<'a>>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => Ok(Some(ObjectReader::new(self.source_name, self.full(key), v, self.sources)?)),
        }
    }

    pub fn required_object(&self, key: &str) -> Result<ObjectReader<'a>> {
        self.object(key)?.ok_or_else(|| self.error(key, "missing (expected an object)"))
    }

    /// A quantity: either a plain number or `{ "value": x, "unit": "...", "source": "..." }`.
    /// `unit` must match when given.
    pub fn quantity(&self, key: &str, unit: &str, bound: Bound) -> Result<Option<f64>> {
        let Some(v) = self.get(key) else {
            return Ok(None);
        };
        let number = match v {
            Value::Number(n) => n.as_f64(),
            Value::Object(m) => {
                for k in m.keys() {
                    if !matches!(k.as_str(), "value" | "unit" | "source") {
                        return Err(Error::UnknownKey {
                            source_name: self.source_name.to_string(),
                            path: format!("{}.{}", self.full(key), k),
                            expected: "value, unit, source".into(),
                        });
                    }
                }
                if let Some(u) = m.get("unit") {
                    let u = u.as_str().unwrap_or("");
                    if u != unit {
                        return Err(self.error(key, format!("unit must be \"{unit}\", got \"{u}\"")));
                    }
                }
                if let Some(s) = m.get("source").and_then(Value::as_str) {
                    self.sources.borrow_mut().insert(self.full(key), s.to_string());
                }
                m.get("value").and_then(Value::as_f64)
            }
            _ => None,
        };
        let x = number.ok_or_else(|| {
            self.error(
                key,
                format!("expected a number (or {{\"value\": number, \"unit\": \"{unit}\", \"source\": ...}}), got {}", type_name(v)),
            )
        })?;
        let ok = x.is_finite()
            && match bound {
                Bound::Positive => x > 0.0,
                Bound::NonNegative => x >= 0.0,
                Bound::Within(lo, hi) => (lo..=hi).contains(&x),
                Bound::Integer(lo, hi) => (lo..=hi).contains(&x) && x.fract() == 0.0,
                Bound::Finite => true,
            };
        if !ok {
            let want = match bound {
                Bound::Positive => "a finite number > 0".to_string(),
                Bound::NonNegative => "a finite number >= 0".to_string(),
                Bound::Within(lo, hi) => format!("a number in [{lo}, {hi}]"),
                Bound::Integer(lo, hi) => format!("a whole number from {lo} to {hi}"),
                Bound::Finite => "a finite number".to_string(),
            };
            return Err(self.error(key, format!("{x} is not allowed (expected {want}, unit {unit})")));
        }
        Ok(Some(x))
    }

    pub fn required_quantity(&self, key: &str, unit: &str, bound: Bound) -> Result<f64> {
        self.quantity(key, unit, bound)?
            .ok_or_else(|| self.error(key, format!("missing (expected a number in {unit})")))
    }

    /// A string choice, either plain or `{ "value": "...", "source": "..." }`.
    pub fn choice(&self, key: &str, allowed: &[&str]) -> Result<Option<String>> {
        let Some(v) = self.get(key) else {
            return Ok(None);
        };
        let s = match v {
            Value::String(s) => Some(s.clone()),
            Value::Object(m) => {
                for k in m.keys() {
                    if !matches!(k.as_str(), "value" | "source") {
                        return Err(Error::UnknownKey {
                            source_name: self.source_name.to_string(),
                            path: format!("{}.{}", self.full(key), k),
                            expected: "value, source".into(),
                        });
                    }
                }
                if let Some(s) = m.get("source").and_then(Value::as_str) {
                    self.sources.borrow_mut().insert(self.full(key), s.to_string());
                }
                m.get("value").and_then(Value::as_str).map(str::to_string)
            }
            _ => None,
        };
        match s {
            Some(s) if allowed.contains(&s.as_str()) => Ok(Some(s)),
            Some(s) => Err(self.error(key, format!("\"{s}\" is not one of: {}", allowed.join(", ")))),
            None => Err(self.error(key, format!("expected a string, one of: {}", allowed.join(", ")))),
        }
    }

    pub fn string(&self, key: &str) -> Result<Option<String>> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(self.error(key, format!("expected a string, got {}", type_name(v)))),
        }
    }

    /// Fails on the first key that was never read.
    pub fn finish(&self, expected: &[&str]) -> Result<()> {
        let used = self.used.borrow();
        for k in self.map.keys() {
            if !used.contains(k) {
                return Err(Error::UnknownKey {
                    source_name: self.source_name.to_string(),
                    path: self.full(k),
                    expected: expected.join(", "),
                });
            }
        }
        Ok(())
    }
}

pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}
