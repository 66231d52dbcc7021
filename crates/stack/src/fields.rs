//! Structs read key by key, so that one can hold another's fields beside its own.
//!
//! A grid cell's JSON and `kfc-car`'s `[trajectory]` are flat: the reference's fields
//! ([`ReferenceSpec`](crate::ReferenceSpec)) sit beside the run's or the car's own. serde's
//! `#[serde(flatten)]` does that by buffering the values, which loses what a user needs from an
//! error: the key's path and its line (`[trajectory]: invalid type` instead of `car.toml:12:
//! [trajectory] speed_mps: invalid type`), and it cannot refuse unknown keys. [`ReadFields`]
//! reads each value straight from the deserializer, so its errors keep the key's path
//! (`serde_path_to_error`) and place (the TOML parser's span), and an unknown key is an error
//! naming it and the fields there are.

use serde::de::{DeserializeSeed, Error, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};

/// A struct whose fields are read one key at a time from a map, starting from its `Default`
/// (every field optional, as `#[serde(default)]`).
pub trait ReadFields: Default {
    /// Read the value of `key` from `map` into its field; `Ok(false)` when `key` is not one of
    /// this type's fields (the value is then not read).
    ///
    /// # Errors
    /// The deserializer's error for a value of the wrong type.
    fn read_field<'de, A: MapAccess<'de>>(&mut self, key: &str, map: &mut A) -> Result<bool, A::Error>;

    /// The names of the fields, for the error of an unknown key.
    fn field_names(out: &mut Vec<&'static str>);
}

/// Deserialize `T` from a map: each key read by [`ReadFields::read_field`], an unknown key an
/// error naming the fields there are. The `Deserialize` impls of the flat types call this.
///
/// # Errors
/// The first bad value's error, or `unknown field`.
pub fn deserialize<'de, D: Deserializer<'de>, T: ReadFields>(deserializer: D) -> Result<T, D::Error> {
    struct Fields<T>(std::marker::PhantomData<T>);
    impl<'de, T: ReadFields> Visitor<'de> for Fields<T> {
        type Value = T;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a table of fields")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<T, A::Error> {
            let mut out = T::default();
            let mut names = Vec::new();
            T::field_names(&mut names);
            while let Some(key) = map.next_key_seed(Known(&names))? {
                if !out.read_field(&key, &mut map)? {
                    return Err(A::Error::custom(format!("field `{key}` was not read")));
                }
            }
            Ok(out)
        }
    }
    /// A key that must be one of the names: refused while the key is read, so that the
    /// deserializer places the error at the key.
    struct Known<'a>(&'a [&'static str]);
    impl<'de> DeserializeSeed<'de> for Known<'_> {
        type Value = String;
        fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<String, D::Error> {
            let key = String::deserialize(deserializer)?;
            if self.0.contains(&key.as_str()) {
                return Ok(key);
            }
            let names: Vec<String> = self.0.iter().map(|n| format!("`{n}`")).collect();
            Err(D::Error::custom(format!("unknown field `{key}`, expected one of {}", names.join(", "))))
        }
    }
    deserializer.deserialize_map(Fields(std::marker::PhantomData))
}

/// Implement [`ReadFields`] and `Deserialize` for a struct from the list of its fields, and,
/// optionally, one field whose own fields sit beside them:
///
/// ```ignore
/// kfc_stack::read_fields!(RunSpec { controller, plant, runs } beside reference: ReferenceSpec);
/// ```
///
/// Each type's test [`check_fields`] checks the list against the struct's serialised fields.
#[macro_export]
macro_rules! read_fields {
    ($ty:ty { $($field:ident),* $(,)? } $(beside $nested:ident : $nested_ty:ty)?) => {
        impl $crate::fields::ReadFields for $ty {
            fn read_field<'de, A: ::serde::de::MapAccess<'de>>(
                &mut self,
                key: &str,
                map: &mut A,
            ) -> ::core::result::Result<bool, A::Error> {
                match key {
                    $(::core::stringify!($field) => {
                        self.$field = map.next_value()?;
                        return Ok(true);
                    })*
                    _ => {}
                }
                $(return $crate::fields::ReadFields::read_field(&mut self.$nested, key, map);)?
                #[allow(unreachable_code)]
                Ok(false)
            }

            fn field_names(out: &mut ::std::vec::Vec<&'static str>) {
                $(out.push(::core::stringify!($field));)*
                $(<$nested_ty as $crate::fields::ReadFields>::field_names(out);)?
            }
        }

        impl<'de> ::serde::Deserialize<'de> for $ty {
            fn deserialize<D: ::serde::Deserializer<'de>>(deserializer: D) -> ::core::result::Result<Self, D::Error> {
                $crate::fields::deserialize(deserializer)
            }
        }
    };
}

/// The fields a [`ReadFields`] type reads are exactly those it serialises (its default, as a
/// JSON object): for each type's unit test, so that a field added to the struct and not to
/// its [`read_fields!`] list fails.
///
/// # Panics
/// When the two lists differ (a test helper).
#[allow(clippy::panic)]
pub fn check_fields<T: ReadFields + serde::Serialize>() {
    let mut read = Vec::new();
    T::field_names(&mut read);
    read.sort_unstable();
    let written = match serde_json::to_value(T::default()) {
        Ok(serde_json::Value::Object(map)) => map.keys().cloned().collect::<Vec<_>>(),
        other => panic!("not a struct: {other:?}"),
    };
    let mut written: Vec<&str> = written.iter().map(String::as_str).collect();
    written.sort_unstable();
    assert_eq!(read, written, "the read_fields! list and the struct's fields differ");
}
