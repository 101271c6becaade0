//! Raw C arguments made into checked Rust values. A NULL, misaligned or oversized pointer, or a
//! flag byte other than 0 or 1, is an error that names the argument, never undefined behaviour.
//!
//! What cannot be checked stays the caller's promise (see each function's `# Safety`): that a
//! non-NULL pointer really points to that many elements, which no other thread writes meanwhile.

use std::ffi::{c_char, CStr};
use std::mem::size_of;
use std::ops::Range;
use std::path::Path;

use super::error::{Error, Result, JP_ERR_NULL_POINTER, JP_ERR_SIZE_OVERFLOW, JP_ERR_ZERO_SIZE};

/// [`JP_ERR_NULL_POINTER`] for argument `name`.
pub fn null(name: &str) -> Error {
    Error::new(JP_ERR_NULL_POINTER, format!("`{name}` is NULL"))
}

/// A size that must not be zero.
pub fn nonzero(name: &str, value: usize) -> Result<usize> {
    if value == 0 {
        return Err(Error::new(JP_ERR_ZERO_SIZE, format!("`{name}` is 0")));
    }
    Ok(value)
}

/// `a * b` elements, or [`JP_ERR_SIZE_OVERFLOW`] naming the product.
pub fn product(name: &str, a: usize, b: usize) -> Result<usize> {
    a.checked_mul(b).ok_or_else(|| {
        Error::new(
            JP_ERR_SIZE_OVERFLOW,
            format!("`{name}` = {a} * {b} overflows size_t"),
        )
    })
}

/// Checks that the array `name` (`len` elements) holds `rows` rows of `width` (the `shape`
/// names it, e.g. `obs_dim`), as `{name}_len`.
pub fn rows_len(name: &str, len: usize, rows: usize, width: usize, shape: &str) -> Result<()> {
    let expected = product(&format!("rows x {shape}"), rows, width)?;
    if len == expected {
        Ok(())
    } else {
        Err(Error::arg(
            &format!("{name}_len"),
            format!("is {len}, expected rows x {shape} = {rows} x {width}"),
        ))
    }
}

/// Checks what `std::slice::from_raw_parts` requires of a pointer to `len` elements, short of
/// the memory actually being there.
pub fn check_array<T>(name: &str, ptr: *const T, len: usize) -> Result<()> {
    if ptr.is_null() {
        return Err(null(name));
    }
    if !ptr.is_aligned() {
        return Err(Error::arg(
            name,
            format!("is not aligned to {} bytes", align_of::<T>()),
        ));
    }
    if len > isize::MAX as usize / size_of::<T>().max(1) {
        return Err(Error::new(
            JP_ERR_SIZE_OVERFLOW,
            format!("`{name}`: {len} elements exceed the address space"),
        ));
    }
    Ok(())
}

/// The `len` elements at `ptr`; NULL is accepted for an empty array only.
///
/// # Safety
/// A non-NULL `ptr` must point to `len` initialised elements that nobody writes during `'a`.
pub unsafe fn slice<'a, T>(name: &str, ptr: *const T, len: usize) -> Result<&'a [T]> {
    if len == 0 {
        return Ok(&[]);
    }
    check_array(name, ptr, len)?;
    // SAFETY: checked non-NULL, aligned and within isize::MAX bytes; the caller promises the rest.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// Like [`slice()`], but NULL means "not given" whatever `len` is.
///
/// # Safety
/// As for [`slice()`].
pub unsafe fn optional_slice<'a, T>(
    name: &str,
    ptr: *const T,
    len: usize,
) -> Result<Option<&'a [T]>> {
    if ptr.is_null() {
        return Ok(None);
    }
    // SAFETY: forwarded from the caller.
    unsafe { slice(name, ptr, len) }.map(Some)
}

/// The `len` elements at `ptr`, to be overwritten; NULL is accepted for an empty array only.
///
/// # Safety
/// A non-NULL `ptr` must point to `len` writable elements that nothing else reads or writes
/// during `'a`, including the other arguments of the same call.
pub unsafe fn slice_mut<'a, T>(name: &str, ptr: *mut T, len: usize) -> Result<&'a mut [T]> {
    if len == 0 {
        return Ok(&mut []);
    }
    check_array(name, ptr, len)?;
    // SAFETY: checked non-NULL, aligned and within isize::MAX bytes; the caller promises the rest.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

/// `len` flags given as bytes 0 or 1, viewed as `bool`s. Other byte values are refused: they
/// are no valid `bool`, and more likely a caller's mistake (a wrong buffer) than a truth value.
///
/// # Safety
/// As for [`slice()`].
pub unsafe fn flags<'a>(name: &str, ptr: *const u8, len: usize) -> Result<&'a [bool]> {
    // SAFETY: forwarded from the caller.
    let bytes = unsafe { slice(name, ptr, len) }?;
    if let Some(i) = bytes.iter().position(|&b| b > 1) {
        return Err(Error::arg(
            name,
            format!("[{i}] is {} (flags must be 0 or 1)", bytes[i]),
        ));
    }
    // SAFETY: every byte is 0 or 1, the two valid bit patterns of `bool`, which has the size and
    // alignment of `u8`.
    Ok(unsafe { std::slice::from_raw_parts(bytes.as_ptr().cast::<bool>(), bytes.len()) })
}

/// Like [`flags`], but NULL means "not given".
///
/// # Safety
/// As for [`slice()`].
pub unsafe fn optional_flags<'a>(
    name: &str,
    ptr: *const u8,
    len: usize,
) -> Result<Option<&'a [bool]>> {
    if ptr.is_null() {
        return Ok(None);
    }
    // SAFETY: forwarded from the caller.
    unsafe { flags(name, ptr, len) }.map(Some)
}

/// An `int32_t` used as a boolean: 0 or 1.
pub fn flag(name: &str, value: i32) -> Result<bool> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(Error::arg(name, format!("is {v} (must be 0 or 1)"))),
    }
}

/// The value `ptr` points to.
///
/// # Safety
/// A non-NULL `ptr` must point to an initialised `T`.
pub unsafe fn read<T: Copy>(name: &str, ptr: *const T) -> Result<T> {
    check_array(name, ptr, 1)?;
    // SAFETY: checked non-NULL and aligned; the caller promises an initialised value.
    Ok(unsafe { ptr.read() })
}

/// Checks an output pointer that the call will write one `T` to, once it has succeeded.
/// (It stays a raw pointer until then, so that it may alias the inputs harmlessly.)
pub fn out<T>(name: &str, ptr: *mut T) -> Result<()> {
    check_array(name, ptr.cast_const(), 1)
}

/// A NUL-terminated C string.
///
/// # Safety
/// A non-NULL `ptr` must point to a NUL-terminated string that nobody writes during `'a`.
pub unsafe fn c_str<'a>(name: &str, ptr: *const c_char) -> Result<&'a CStr> {
    if ptr.is_null() {
        return Err(null(name));
    }
    // SAFETY: non-NULL; the caller promises a NUL-terminated string.
    Ok(unsafe { CStr::from_ptr(ptr) })
}

/// A NUL-terminated C string holding UTF-8 text.
///
/// # Safety
/// As for [`c_str`].
pub unsafe fn text<'a>(name: &str, ptr: *const c_char) -> Result<&'a str> {
    // SAFETY: forwarded from the caller.
    let s = unsafe { c_str(name, ptr) }?;
    s.to_str()
        .map_err(|e| Error::arg(name, format!("is not UTF-8 ({e})")))
}

/// A file path, taken as the bytes of a NUL-terminated C string.
///
/// # Safety
/// As for [`c_str`].
pub unsafe fn path<'a>(name: &str, ptr: *const c_char) -> Result<&'a Path> {
    use std::os::unix::ffi::OsStrExt;
    // SAFETY: forwarded from the caller.
    let s = unsafe { c_str(name, ptr) }?;
    Ok(Path::new(std::ffi::OsStr::from_bytes(s.to_bytes())))
}

/// The bytes an array occupies, for [`disjoint`].
pub fn span<T>(values: &[T]) -> Range<usize> {
    let r = values.as_ptr_range();
    r.start as usize..r.end as usize
}

/// Checks that the output array `out` (`out_len` elements) shares no byte with any input:
/// Rust may not read an array while writing to it.
pub fn disjoint<T>(
    out_name: &str,
    out: *mut T,
    out_len: usize,
    inputs: &[(&str, Range<usize>)],
) -> Result<()> {
    let start = out as usize;
    let end = start.saturating_add(out_len.saturating_mul(size_of::<T>()));
    match inputs.iter().find(|(_, r)| start < r.end && r.start < end) {
        Some((name, _)) => Err(Error::arg(out_name, format!("overlaps the input `{name}`"))),
        None => Ok(()),
    }
}
