//! The ordered `name → value` map in which every per-interface and per-cell result is
//! reported (tensions, pressures, their errors and residuals, stage timings): its own module so
//! that the inference methods and the report that gathers their results both use it.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// An ordered `name → value` map (serialised as a JSON object in insertion order, so interfaces
/// and cells appear in label order rather than string order). `T = f64` for measured values;
/// `T = Option<f64>` for standard errors, where `None` (JSON `null`) is "not estimable".
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledValues<T = f64>(pub Vec<(String, T)>);

impl<T> Default for LabelledValues<T> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

impl<T: Copy> LabelledValues<T> {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.0.len()
    }
    /// Whether there is no entry.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// The `(name, value)` pairs in insertion order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, T)> {
        self.0.iter().map(|(k, v)| (k.as_str(), *v))
    }
}

impl LabelledValues<f64> {
    /// Value of `name` (an interface `"a-b"` or a cell label), if present.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(k, _)| k == name).map(|&(_, v)| v)
    }
}

impl LabelledValues<Option<f64>> {
    /// Standard error of `name`: `None` when `name` is absent or its error is not estimable.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(k, _)| k == name).and_then(|&(_, v)| v)
    }
    /// Whether `name` is listed with a `null` ("not estimable") error.
    pub fn is_not_estimable(&self, name: &str) -> bool {
        self.0.iter().any(|(k, v)| k == name && v.is_none())
    }
    /// The estimable errors only.
    pub fn estimable(&self) -> impl Iterator<Item = (&str, f64)> {
        self.0.iter().filter_map(|(k, v)| v.map(|v| (k.as_str(), v)))
    }
}

impl<T: Serialize> Serialize for LabelledValues<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for LabelledValues<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = LabelledValues<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of numbers")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, T>()? {
                    out.push((k, v));
                }
                Ok(LabelledValues(out))
            }
        }
        d.deserialize_map(V(PhantomData))
    }
}
