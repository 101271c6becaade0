//! Copying Java arrays and strings in and out, with a null check that names the argument.
//! Lengths are the library's business: it checks them and says what it expected.

use jni::objects::{JFloatArray, JObject, JObjectArray, JPrimitiveArray, JString, TypeArray};
use jni::refs::Reference;
use jni::Env;

use super::{ArrayError, Result};

fn non_null(name: &'static str, value: &JObject<'_>) -> Result<()> {
    if value.is_null() {
        Err(ArrayError::argument(name, "is null"))
    } else {
        Ok(())
    }
}

/// The contents of a Java `float[]`/`boolean[]` argument.
pub fn read<T: TypeArray + Default + Clone>(
    env: &Env<'_>,
    name: &'static str,
    array: &JPrimitiveArray<'_, T>,
) -> Result<Vec<T>> {
    non_null(name, array)?;
    let mut buf = vec![T::default(); array.len(env)?];
    array.get_region(env, 0, &mut buf)?;
    Ok(buf)
}

/// Like [`read`], but a null array is `None`.
pub fn read_optional(
    env: &Env<'_>,
    name: &'static str,
    array: &JFloatArray<'_>,
) -> Result<Option<Vec<f32>>> {
    if array.is_null() {
        return Ok(None);
    }
    read(env, name, array).map(Some)
}

/// Checks that the Java output array `out` is there and holds exactly `expected` elements, so
/// that a call can refuse it before it changes anything.
pub fn check_output<T: TypeArray>(
    env: &Env<'_>,
    name: &'static str,
    out: &JPrimitiveArray<'_, T>,
    expected: usize,
) -> Result<()> {
    non_null(name, out)?;
    let len = out.len(env)?;
    if len != expected {
        return Err(ArrayError::argument(
            name,
            format!("has {len} elements, expected {expected}"),
        ));
    }
    Ok(())
}

/// Copies `values` into the Java output array `out`, which must have exactly that length.
pub fn write<T: TypeArray>(
    env: &Env<'_>,
    name: &'static str,
    out: &JPrimitiveArray<'_, T>,
    values: &[T],
) -> Result<()> {
    check_output(env, name, out, values.len())?;
    out.set_region(env, 0, values)?;
    Ok(())
}

/// A Java `String` argument.
pub fn string(env: &Env<'_>, name: &'static str, value: &JString<'_>) -> Result<String> {
    non_null(name, value)?;
    Ok(value.try_to_string(env)?)
}

/// A Java `String[]` argument (no null elements).
pub fn strings(
    env: &mut Env<'_>,
    name: &'static str,
    values: &JObjectArray<'_, JString<'_>>,
) -> Result<Vec<String>> {
    non_null(name, values)?;
    (0..values.len(env)?)
        .map(|i| {
            let s = values.get_element(env, i)?;
            string(env, name, &s)
        })
        .collect()
}
