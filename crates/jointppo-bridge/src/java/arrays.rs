//! Java arguments in and out: arrays and strings copied, with a null check that names the
//! argument, and counts. Lengths are the library's business: it checks them and says what it
//! expected.

use jni::objects::{
    JFloatArray, JIntArray, JObject, JObjectArray, JPrimitiveArray, JString, TypeArray,
};
use jni::refs::Reference;
use jni::sys::jint;
use jni::Env;

use super::error::{Error, Result};

fn non_null(name: &'static str, value: &JObject<'_>) -> Result<()> {
    if value.is_null() {
        Err(Error::argument(name, "is null"))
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
    let mut buf = vec![T::default(); array.len(env).map_err(Error::Jni)?];
    array.get_region(env, 0, &mut buf).map_err(Error::Jni)?;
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
    let len = out.len(env).map_err(Error::Jni)?;
    if len != expected {
        return Err(Error::argument(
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
    out.set_region(env, 0, values).map_err(Error::Jni)
}

/// A Java `String` argument.
pub fn string(env: &Env<'_>, name: &'static str, value: &JString<'_>) -> Result<String> {
    non_null(name, value)?;
    value.try_to_string(env).map_err(Error::Jni)
}

/// A Java `String[]` argument (no null elements).
pub fn strings(
    env: &mut Env<'_>,
    name: &'static str,
    values: &JObjectArray<'_, JString<'_>>,
) -> Result<Vec<String>> {
    non_null(name, values)?;
    (0..values.len(env).map_err(Error::Jni)?)
        .map(|i| {
            let s = values.get_element(env, i).map_err(Error::Jni)?;
            string(env, name, &s)
        })
        .collect()
}

/// A new Java `int[]` holding `values` (a shape, say).
pub fn ints<'local>(env: &mut Env<'local>, values: &[i32]) -> Result<JIntArray<'local>> {
    let out = env.new_int_array(values.len()).map_err(Error::Jni)?;
    out.set_region(env, 0, values).map_err(Error::Jni)?;
    Ok(out)
}

/// A Java `int` count or size as a `usize`; a negative one is refused (zero, where it is
/// unusable, is the library's to refuse).
pub fn count(name: &'static str, value: jint) -> Result<usize> {
    usize::try_from(value)
        .map_err(|_| Error::argument(name, format!("is {value}, must be at least 1")))
}
