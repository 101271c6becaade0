//! The safetensors container of every jointppo file (checkpoints, policy files, segments,
//! published parameters): `.safetensors` (loadable from PyTorch with
//! `safetensors.torch.load_file`) whose metadata carries the format, its version and JSON
//! entries (a checkpoint: the config and the agent's non-tensor state), and a checksum over
//! all of it, checked on load. The core reads and writes its checkpoints with it. A file is written to a temporary file of its own
//! beside the target (created exclusively, so concurrent saves never share one), synced, then
//! renamed over the target: a save that fails or is killed never leaves a torn file, a failed
//! one leaves no temporary file, and a killed one's is removed by the next save or load of the
//! same target. Only regular files are read.

use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{Error, Result};

/// Metadata key naming the file format, and its value.
pub const FORMAT_KEY: &str = "format";
/// The value of [`FORMAT_KEY`] in every checkpoint.
pub const FORMAT: &str = "jointppo-checkpoint";
/// Metadata key of the format version, and the version this build writes.
pub const VERSION_KEY: &str = "format_version";
/// The format version this build writes.
pub const VERSION: &str = "2";
/// The versions this build reads. Version 2 carries a checksum (see [`CHECKSUM_KEY`]), and its
/// agent checkpoints may hold a step awaiting its `observe` (its action half only) and key
/// `unclipped_by_kind` by loss kind. Version 1 files have no checksum: anyone could relabel a
/// version 2 file as 1 to slip an edit past it, so they are read only by [`upgrade`], which
/// whoever trusts the file runs on purpose (`jointppo upgrade`).
pub const READABLE_VERSIONS: [&str; 2] = ["1", "2"];
/// The version without a checksum, which only [`upgrade`] reads.
const UNCHECKED_VERSION: &str = "1";
/// Metadata key of the checksum: FNV-1a (64 bit) over every tensor (name, dtype, shape, bytes,
/// in name order) and every other metadata entry (in key order), as `fnv1a64:` and hex.
pub const CHECKSUM_KEY: &str = "checksum";
/// The largest file [`read`] accepts (a bound against reading a device or a runaway file).
pub const MAX_FILE_BYTES: u64 = 64 << 30;

/// A named `f32` array owned for storing: name, shape, row-major values.
pub type NamedArray = (String, Vec<usize>, Vec<f32>);

/// Borrows owned arrays for [`write()`] / [`to_bytes`].
pub fn f32_arrays(owned: &[NamedArray]) -> Vec<(String, Array<'_>)> {
    owned
        .iter()
        .map(|(name, shape, data)| {
            (
                name.clone(),
                Array::F32 {
                    shape: shape.clone(),
                    data,
                },
            )
        })
        .collect()
}

/// One named array to store.
pub enum Array<'a> {
    /// 32-bit floats of the given shape, row-major.
    F32 {
        /// The array's shape.
        shape: Vec<usize>,
        /// Its values, as many as the shape's product.
        data: &'a [f32],
    },
    /// Booleans of the given shape, stored as bytes.
    Bool {
        /// The array's shape.
        shape: Vec<usize>,
        /// Its values, as many as the shape's product.
        data: &'a [bool],
    },
}

/// An array read back.
#[derive(Clone, Debug)]
pub struct StoredArray {
    /// The stored element type.
    pub dtype: Dtype,
    /// The array's shape.
    pub shape: Vec<usize>,
    /// The raw little-endian bytes.
    pub bytes: Vec<u8>,
}

impl StoredArray {
    /// The values as `f32`; an error naming `path` and `name` unless the array is F32.
    pub fn to_f32(&self, path: &Path, name: &str) -> Result<Vec<f32>> {
        if self.dtype != Dtype::F32 {
            return Err(bad(
                path,
                format!("tensor `{name}` is {:?}, expected F32", self.dtype),
            ));
        }
        Ok(self
            .bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// The values as booleans; an error naming `path` and `name` unless the array is U8.
    pub fn to_bool(&self, path: &Path, name: &str) -> Result<Vec<bool>> {
        if self.dtype != Dtype::U8 {
            return Err(bad(
                path,
                format!("tensor `{name}` is {:?}, expected U8", self.dtype),
            ));
        }
        Ok(self.bytes.iter().map(|&b| b != 0).collect())
    }
}

/// A checkpoint read from disk.
pub struct Checkpoint {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its arrays by name.
    pub arrays: HashMap<String, StoredArray>,
    /// Its metadata (format, version, config, ...).
    pub metadata: HashMap<String, String>,
}

fn bad(path: &Path, reason: impl Into<String>) -> Error {
    Error::Checkpoint {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl Checkpoint {
    /// The metadata entry `key`, or an error naming it.
    pub fn meta(&self, key: &str) -> Result<&str> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| bad(&self.path, format!("metadata has no `{key}` entry")))
    }

    /// The array `name`, or an error naming it.
    pub fn array(&self, name: &str) -> Result<&StoredArray> {
        self.arrays
            .get(name)
            .ok_or_else(|| bad(&self.path, format!("has no tensor `{name}`")))
    }

    /// The stored `f32` array `key`, which must have shape `expected` and finite values.
    pub fn f32_array(&self, key: &str, expected: &[usize]) -> Result<Vec<f32>> {
        let stored = self.array(key)?;
        if stored.shape != expected {
            return Err(bad(
                &self.path,
                format!(
                    "tensor `{key}` has shape {:?}, the config gives {expected:?}",
                    stored.shape
                ),
            ));
        }
        let data = stored.to_f32(&self.path, key)?;
        crate::error::check_finite(key, &data).map_err(|e| bad(&self.path, e.to_string()))?;
        Ok(data)
    }

    /// Parses the JSON metadata entry `key` as `T`.
    pub fn meta_json<T: for<'de> serde::Deserialize<'de>>(&self, key: &str) -> Result<T> {
        serde_json::from_str(self.meta(key)?)
            .map_err(|e| bad(&self.path, format!("metadata `{key}` is unreadable: {e}")))
    }
}

/// Serialises `arrays` and `metadata`, tagged with `format` and [`VERSION`], in memory;
/// `origin` names the destination in errors.
pub fn to_bytes(
    origin: &Path,
    format: &str,
    arrays: Vec<(String, Array)>,
    mut metadata: HashMap<String, String>,
) -> Result<Vec<u8>> {
    metadata.insert(FORMAT_KEY.into(), format.into());
    metadata.insert(VERSION_KEY.into(), VERSION.into());
    let owned: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = arrays
        .into_iter()
        .map(|(name, a)| match a {
            Array::F32 { shape, data } => (
                name,
                Dtype::F32,
                shape,
                data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ),
            Array::Bool { shape, data } => (
                name,
                Dtype::U8,
                shape,
                data.iter().map(|&b| b as u8).collect(),
            ),
        })
        .collect();
    let checksum = checksum(
        owned.iter().map(|(name, dtype, shape, bytes)| {
            (name.as_str(), *dtype, shape.as_slice(), bytes.as_slice())
        }),
        &metadata,
    );
    metadata.insert(CHECKSUM_KEY.into(), checksum);
    let views = owned
        .iter()
        .map(|(name, dtype, shape, bytes)| {
            TensorView::new(*dtype, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| bad(origin, format!("tensor `{name}`: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    safetensors::serialize(views, &Some(metadata)).map_err(|e| bad(origin, e.to_string()))
}

/// Writes a checkpoint of `arrays` and `metadata` to `path` (see the module doc for how).
pub fn write(
    path: &Path,
    arrays: Vec<(String, Array)>,
    metadata: HashMap<String, String>,
) -> Result<()> {
    let bytes = to_bytes(path, FORMAT, arrays, metadata)?;
    replace_file(path, &bytes)
}

/// Writes `bytes` to `path` as a whole or not at all: into a temporary file of its own beside
/// it (created exclusively), synced, then renamed over it; a failure removes the temporary file.
/// A `path` that exists and is not a regular file is refused. Checkpoints and the CLI's
/// rewritten metrics.jsonl are written this way.
pub fn replace_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Io { path, source }
    };
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(
                "exists and is not a regular file (a directory or a device); not overwriting it",
            ),
        });
    }
    let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
            dir
        }
        None => Path::new("."),
    };
    remove_stale_temps(path);
    let (tmp, mut file) = create_temp_beside(path).map_err(io(path))?;
    let written = file
        .write_all(bytes)
        .and_then(|()| file.sync_all())
        .and_then(|()| std::fs::rename(&tmp, path));
    if let Err(source) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::Io { path: tmp, source });
    }
    // The rename itself is made durable by syncing the directory (best effort: some file
    // systems refuse to open a directory for that).
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The name temporary files beside `target` start with (`.NAME.`, then the writer's process id).
fn temp_prefix(target: &Path) -> String {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "checkpoint".into());
    format!(".{name}.")
}

/// Removes the temporary files that saves to `target` left beside it when they were killed
/// mid-write (their process no longer runs), so no kill leaves one for ever; best effort, run by
/// every save and load of `target`. Only where `/proc` tells which processes run.
fn remove_stale_temps(target: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = temp_prefix(target);
    let dir = target
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let writer = name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(".partial"))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<u32>().ok());
        if writer.is_some_and(|pid| !Path::new(&format!("/proc/{pid}")).exists()) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// A new temporary file in `target`'s directory, named after it and unique to this process and
/// call, created exclusively (never an existing file, never one another save is writing).
fn create_temp_beside(target: &Path) -> std::io::Result<(PathBuf, File)> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let prefix = temp_prefix(target);
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let tmp = target.with_file_name(format!(
            "{prefix}{}-{n}-{nanos:08x}.partial",
            std::process::id()
        ));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(file) => return Ok((tmp, file)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Reads and checks a checkpoint written by [`write()`]: a regular file of at most
/// [`MAX_FILE_BYTES`] (a FIFO, a device or a directory is refused before it is opened).
pub fn read(path: &Path) -> Result<Checkpoint> {
    from_bytes(&read_bytes(path)?, FORMAT, path)
}

/// The bytes of the file `path`, for [`from_bytes`]: a regular file of at most
/// [`MAX_FILE_BYTES`] (a FIFO, a device or a directory is refused before it is opened).
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    remove_stale_temps(path);
    if !meta.is_file() {
        return Err(bad(
            path,
            "is not a regular file (a directory, FIFO, socket or device); checkpoints are files",
        ));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(bad(
            path,
            format!(
                "is {} bytes, more than a checkpoint may be ({MAX_FILE_BYTES})",
                meta.len()
            ),
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(bad(
            path,
            "grew past the size a checkpoint may be while it was read",
        ));
    }
    Ok(bytes)
}

/// The checksum of [`CHECKSUM_KEY`] over `tensors` and `metadata` (which may hold the checksum
/// itself: it is left out).
fn checksum<'a>(
    tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize], &'a [u8])>,
    metadata: &HashMap<String, String>,
) -> String {
    struct Fnv(u64);
    impl Fnv {
        fn eat(&mut self, bytes: &[u8]) {
            for &b in bytes {
                self.0 = (self.0 ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
            // A separator, so that ("ab", "c") and ("a", "bc") differ.
            self.0 = (self.0 ^ 0xff).wrapping_mul(0x0100_0000_01b3);
        }
    }
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let mut tensors: Vec<_> = tensors.collect();
    tensors.sort_by(|a, b| a.0.cmp(b.0));
    for (name, dtype, shape, bytes) in tensors {
        h.eat(name.as_bytes());
        h.eat(format!("{dtype:?}{shape:?}").as_bytes());
        h.eat(bytes);
    }
    let mut entries: Vec<_> = metadata
        .iter()
        .filter(|(k, _)| *k != CHECKSUM_KEY)
        .collect();
    entries.sort();
    for (k, v) in entries {
        h.eat(k.as_bytes());
        h.eat(v.as_bytes());
    }
    format!("fnv1a64:{:016x}", h.0)
}

/// The `format` entry of the metadata of safetensors `bytes` (`None` without one); errors for
/// bytes that are not safetensors. `origin` names their source in errors.
pub fn format_of(bytes: &[u8], origin: &Path) -> Result<Option<String>> {
    Ok(header_metadata(bytes, origin)?.remove(FORMAT_KEY))
}

fn header_metadata(bytes: &[u8], origin: &Path) -> Result<HashMap<String, String>> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| {
        bad(
            origin,
            format!("not a safetensors file (truncated or corrupted?): {e:?}"),
        )
    })?;
    Ok(header.metadata().clone().unwrap_or_default())
}

/// Parses bytes made by [`to_bytes`] with `format`; `origin` names their source in errors.
/// A version 1 file is refused, with the command that upgrades it (see [`READABLE_VERSIONS`]).
pub fn from_bytes(bytes: &[u8], format: &str, origin: &Path) -> Result<Checkpoint> {
    let ckpt = parse(bytes, format, origin)?;
    if ckpt.metadata.get(VERSION_KEY).map(String::as_str) == Some(UNCHECKED_VERSION) {
        return Err(bad(
            origin,
            format!(
                "is format version 1, which carries no checksum, so it is not loaded as it is; \
                 if you trust the file, rewrite it as version 2 with `jointppo upgrade {}`",
                origin.display()
            ),
        ));
    }
    Ok(ckpt)
}

/// Rewrites the version 1 file `path` as version 2 with its checksum, to `out` (which may be
/// `path`), keeping its format, tensors and metadata; returns the format. Only for files the
/// caller trusts: a version 1 file's contents cannot be checked.
pub fn upgrade(path: &Path, out: &Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    let format = format_of(&bytes, path)?.ok_or_else(|| {
        bad(
            path,
            "a safetensors file, but not a jointppo file (no `format` metadata)",
        )
    })?;
    let ckpt = parse(&bytes, &format, path)?;
    if ckpt.metadata.get(VERSION_KEY).map(String::as_str) != Some(UNCHECKED_VERSION) {
        return Err(bad(
            path,
            format!("is format version {VERSION} already; nothing to upgrade"),
        ));
    }
    let mut owned = Vec::new();
    let mut names: Vec<&String> = ckpt.arrays.keys().collect();
    names.sort();
    for name in names {
        let a = &ckpt.arrays[name];
        let values = match a.dtype {
            Dtype::F32 => Stored::F32(a.to_f32(path, name)?),
            Dtype::U8 => Stored::Bool(a.to_bool(path, name)?),
            other => {
                return Err(bad(
                    path,
                    format!("tensor `{name}` is {other:?}; jointppo files hold F32 and U8"),
                ))
            }
        };
        owned.push((name.clone(), a.shape.clone(), values));
    }
    let arrays = owned
        .iter()
        .map(|(name, shape, values)| {
            let shape = shape.clone();
            let array = match values {
                Stored::F32(data) => Array::F32 { shape, data },
                Stored::Bool(data) => Array::Bool { shape, data },
            };
            (name.clone(), array)
        })
        .collect();
    let mut metadata = ckpt.metadata;
    for key in [FORMAT_KEY, VERSION_KEY, CHECKSUM_KEY] {
        metadata.remove(key);
    }
    replace_file(out, &to_bytes(out, &format, arrays, metadata)?)?;
    Ok(format)
}

/// An array's values as [`upgrade`] holds them while it writes them again.
enum Stored {
    F32(Vec<f32>),
    Bool(Vec<bool>),
}

/// Parses bytes of any readable version; a version 2 file's checksum is checked.
fn parse(bytes: &[u8], format: &str, origin: &Path) -> Result<Checkpoint> {
    let metadata = header_metadata(bytes, origin)?;
    match metadata.get(FORMAT_KEY) {
        Some(f) if f == format => {}
        Some(f) => return Err(bad(origin, format!("holds a `{f}`, not a `{format}`"))),
        None if format == FORMAT => {
            return Err(bad(
                origin,
                "a safetensors file, but not a jointppo checkpoint (no `format` metadata)",
            ))
        }
        None => {
            return Err(bad(
                origin,
                format!("not a `{format}` (no `format` metadata)"),
            ))
        }
    }
    match metadata.get(VERSION_KEY) {
        Some(v) if READABLE_VERSIONS.contains(&v.as_str()) => {}
        other => {
            return Err(bad(
                origin,
                format!(
                    "format version {:?}; this build reads versions {}",
                    other.map(String::as_str).unwrap_or("none"),
                    READABLE_VERSIONS.join(" and ")
                ),
            ))
        }
    }
    let tensors = SafeTensors::deserialize(bytes).map_err(|e| {
        bad(
            origin,
            format!("tensor data unreadable (truncated or corrupted?): {e:?}"),
        )
    })?;
    let arrays: HashMap<String, StoredArray> = tensors
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let stored = StoredArray {
                dtype: view.dtype(),
                shape: view.shape().to_vec(),
                bytes: view.data().to_vec(),
            };
            (name, stored)
        })
        .collect();
    if metadata
        .get(VERSION_KEY)
        .is_some_and(|v| v != UNCHECKED_VERSION)
    {
        let stored = arrays
            .iter()
            .map(|(n, a)| (n.as_str(), a.dtype, a.shape.as_slice(), a.bytes.as_slice()));
        let expected = checksum(stored, &metadata);
        match metadata.get(CHECKSUM_KEY) {
            Some(c) if *c == expected => {}
            Some(c) => {
                return Err(bad(
                    origin,
                    format!("is corrupted: its checksum is {c}, its contents give {expected}"),
                ))
            }
            None => return Err(bad(origin, "has no checksum (a version 2 file must)")),
        }
    }
    Ok(Checkpoint {
        path: origin.to_path_buf(),
        arrays,
        metadata,
    })
}
