//! Checkpoint files: `.safetensors` (loadable from PyTorch with `safetensors.torch.load_file`)
//! whose metadata carries the format, the config and the agent's non-tensor state as JSON.
//! Files are written to a temporary name and renamed, so a failed save never leaves a torn file.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{Error, Result};

/// Metadata key naming the file format, and its value.
pub const FORMAT_KEY: &str = "format";
pub const FORMAT: &str = "jointppo-checkpoint";
/// Metadata key of the format version, and the version this build writes.
pub const VERSION_KEY: &str = "format_version";
pub const VERSION: &str = "2";
/// The versions this build reads. Version 2 agent checkpoints may hold a step awaiting its
/// `observe` (its action half only) and key `unclipped_by_kind` by loss kind; version 1 files
/// load as they are.
pub const READABLE_VERSIONS: [&str; 2] = ["1", "2"];

/// A named `f32` array owned for storing: name, shape, row-major values.
pub type NamedArray = (String, Vec<usize>, Vec<f32>);

/// Borrows owned arrays for [`write`] / [`to_bytes`].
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
    F32 { shape: Vec<usize>, data: &'a [f32] },
    Bool { shape: Vec<usize>, data: &'a [bool] },
}

/// An array read back.
#[derive(Clone, Debug)]
pub struct StoredArray {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

impl StoredArray {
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
    pub path: PathBuf,
    pub arrays: HashMap<String, StoredArray>,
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

    /// Copies the stored array `key` into `target`; shapes must agree and values be finite.
    pub fn copy_into(&self, key: &str, target: &tch::Tensor) -> Result<()> {
        let expected: Vec<usize> = target.size().iter().map(|&d| d as usize).collect();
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
        let _guard = tch::no_grad_guard();
        target
            .shallow_clone()
            .copy_(&tch::Tensor::from_slice(&data).view_(target.size()));
        Ok(())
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

/// Writes a checkpoint of `arrays` and `metadata` to `path`.
pub fn write(
    path: &Path,
    arrays: Vec<(String, Array)>,
    metadata: HashMap<String, String>,
) -> Result<()> {
    let bytes = to_bytes(path, FORMAT, arrays, metadata)?;
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let tmp = path.with_extension("safetensors.partial");
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads and checks a checkpoint written by [`write`].
pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    from_bytes(&bytes, FORMAT, path)
}

/// Parses bytes made by [`to_bytes`] with `format`; `origin` names their source in errors.
pub fn from_bytes(bytes: &[u8], format: &str, origin: &Path) -> Result<Checkpoint> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| {
        bad(
            origin,
            format!("not a safetensors file (truncated or corrupted?): {e:?}"),
        )
    })?;
    let metadata = header.metadata().clone().unwrap_or_default();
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
    let arrays = tensors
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
    Ok(Checkpoint {
        path: origin.to_path_buf(),
        arrays,
        metadata,
    })
}
