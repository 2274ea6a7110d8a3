//! A sample as a JSON message and its JSON Schema (the format in docs/operating/recording.md).
//!
//! Every field of a sample type is a [`Field`]: integers as JSON integers, floats as numbers
//! with the non-finite ones as the strings `"NaN"`, `"Infinity"`, `"-Infinity"` (serde_json
//! would write `null` and lose them), fixed arrays at full length, nested samples as objects.
//! [`record!`](crate::record) lists a type's fields once; the message, the decoder and the
//! schema all come from that list, so they cannot disagree. Padding fields are not listed and
//! decode as zero.

use serde_json::{Map, Value, json};

/// Why a JSON message does not decode as a sample: the message names the field's path
/// (`u[3]`, `header.seq`) and what was there.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldError {
    /// Not an integer of the field's type.
    #[error("field `{path}`: expected an integer in {min}..={max}, found {found}")]
    Integer {
        /// The field.
        path: String,
        /// The type's smallest value.
        min: i128,
        /// The type's largest value.
        max: i128,
        /// What was there.
        found: Value,
    },
    /// A JSON number that is not a float.
    #[error("field `{path}`: expected a float, found {found}")]
    Float {
        /// The field.
        path: String,
        /// What was there.
        found: Value,
    },
    /// Neither a number nor one of the strings of the non-finite floats.
    #[error(
        "field `{path}`: expected a number or \"NaN\" / \"Infinity\" / \"-Infinity\", found {found}"
    )]
    Number {
        /// The field.
        path: String,
        /// What was there.
        found: Value,
    },
    /// Not an array of the field's length.
    #[error("field `{path}`: expected an array of {len}, found {found}")]
    Array {
        /// The field.
        path: String,
        /// The field's length.
        len: usize,
        /// What was there ([`kind`]).
        found: String,
    },
    /// Not an object (a nested sample).
    #[error("field `{path}`: expected an object, found {found}")]
    Object {
        /// The field.
        path: String,
        /// What was there ([`kind`]).
        found: String,
    },
    /// An object without one of the sample's fields.
    #[error("field `{path}`: missing member `{member}`")]
    Missing {
        /// The object.
        path: String,
        /// The member that is not there.
        member: String,
    },
}

/// A value that has a JSON form, a decoder and a schema.
pub trait Field: Sized {
    /// The JSON form.
    fn to_json(&self) -> Value;
    /// Decodes `v`; `path` names the field for the error.
    fn from_json(v: &Value, path: &str) -> Result<Self, FieldError>;
    /// The JSON Schema of the JSON form.
    fn schema() -> Value;
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            fn to_json(&self) -> Value {
                json!(*self)
            }
            fn from_json(v: &Value, path: &str) -> Result<Self, FieldError> {
                let n = if let Some(n) = v.as_u64() {
                    <$t>::try_from(n).ok()
                } else {
                    v.as_i64().and_then(|n| <$t>::try_from(n).ok())
                };
                n.ok_or_else(|| FieldError::Integer {
                    path: path.to_string(),
                    min: i128::from(<$t>::MIN),
                    max: i128::from(<$t>::MAX),
                    found: v.clone(),
                })
            }
            fn schema() -> Value {
                json!({"type": "integer", "minimum": <$t>::MIN, "maximum": <$t>::MAX})
            }
        }
    )*};
}
int_field!(u8, i8, u32, u64);

impl Field for f64 {
    fn to_json(&self) -> Value {
        if self.is_finite() {
            json!(*self)
        } else if self.is_nan() {
            json!("NaN")
        } else if *self > 0.0 {
            json!("Infinity")
        } else {
            json!("-Infinity")
        }
    }
    fn from_json(v: &Value, path: &str) -> Result<Self, FieldError> {
        match v {
            Value::Number(n) => n.as_f64().ok_or_else(|| FieldError::Float {
                path: path.to_string(),
                found: v.clone(),
            }),
            Value::String(s) if s == "NaN" => Ok(f64::NAN),
            Value::String(s) if s == "Infinity" => Ok(f64::INFINITY),
            Value::String(s) if s == "-Infinity" => Ok(f64::NEG_INFINITY),
            _ => Err(FieldError::Number {
                path: path.to_string(),
                found: v.clone(),
            }),
        }
    }
    fn schema() -> Value {
        json!({"type": ["number", "string"], "pattern": "^(NaN|-?Infinity)$"})
    }
}

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(Field::to_json).collect())
    }
    fn from_json(v: &Value, path: &str) -> Result<Self, FieldError> {
        let a = v
            .as_array()
            .filter(|a| a.len() == N)
            .ok_or_else(|| FieldError::Array {
                path: path.to_string(),
                len: N,
                found: kind(v),
            })?;
        let mut out = [T::default(); N];
        for (i, (o, x)) in out.iter_mut().zip(a).enumerate() {
            *o = T::from_json(x, &format!("{path}[{i}]"))?;
        }
        Ok(out)
    }
    fn schema() -> Value {
        json!({"type": "array", "items": T::schema(), "minItems": N, "maxItems": N})
    }
}

/// What `v` is, for an error message (an array's length, not its content).
pub fn kind(v: &Value) -> String {
    match v {
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Object(_) => "an object".into(),
        other => other.to_string(),
    }
}

/// The member `name` of object `v`, or an error naming `path`.
pub fn member<'a>(v: &'a Value, path: &str, name: &str) -> Result<&'a Value, FieldError> {
    let obj: &Map<String, Value> = v.as_object().ok_or_else(|| FieldError::Object {
        path: path.to_string(),
        found: kind(v),
    })?;
    obj.get(name).ok_or_else(|| FieldError::Missing {
        path: path.to_string(),
        member: name.to_string(),
    })
}

/// Joins a path and a member name.
pub fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// Implements [`Field`] for a struct by listing its fields (not its padding).
#[macro_export]
macro_rules! record {
    ($t:ty { $($f:ident),* $(,)? }) => {
        impl $crate::json::Field for $t {
            fn to_json(&self) -> serde_json::Value {
                let mut m = serde_json::Map::new();
                $(m.insert(stringify!($f).to_string(), $crate::json::Field::to_json(&self.$f));)*
                serde_json::Value::Object(m)
            }
            fn from_json(
                v: &serde_json::Value,
                path: &str,
            ) -> Result<Self, $crate::json::FieldError> {
                let mut s = <$t>::default();
                $(s.$f = $crate::json::Field::from_json(
                    $crate::json::member(v, path, stringify!($f))?,
                    &$crate::json::join(path, stringify!($f)),
                )?;)*
                Ok(s)
            }
            fn schema() -> serde_json::Value {
                let mut props = serde_json::Map::new();
                $(props.insert(stringify!($f).to_string(), $crate::json::schema_of(|s: &$t| &s.$f));)*
                serde_json::json!({
                    "type": "object",
                    "properties": props,
                    "required": [$(stringify!($f)),*],
                    "additionalProperties": false,
                })
            }
        }
    };
}

/// The schema of the field an accessor returns (so [`record!`](crate::record) needs no types).
pub fn schema_of<S, F: Field>(_: fn(&S) -> &F) -> Value {
    F::schema()
}
