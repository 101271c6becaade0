//! The play-only JNI library of jointppo: the native methods of `jointppo.Policy`
//! (java/src/main/java/jointppo/Policy.java) over [`jointppo_policy::Policy`], without
//! libtorch. Policies live in the bridge's registry and Java holds their handles; every native
//! call catches panics and turns errors into the exceptions `jointppo.Agent` documents
//! (`jointppo_bridge::java`): `IllegalArgumentException` for a bad argument,
//! `IllegalStateException` for a closed handle, `JointPpoException` for the rest (files).

#![warn(missing_docs)]

use std::path::Path;

use jni::objects::{JBooleanArray, JClass, JFloatArray, JIntArray, JString};
use jni::strings::JNIStr;
use jni::sys::{jboolean, jfloat, jint, jlong};
use jni::{Env, EnvUnowned};
use jointppo_bridge::java::{
    self, arrays, ArrayError, JavaError, ILLEGAL_ARGUMENT, ILLEGAL_STATE, JOINTPPO_EXCEPTION,
};
use jointppo_bridge::{HandleError, Registry};
use jointppo_policy::Policy;

/// The error of a native call.
#[derive(Debug, thiserror::Error)]
enum Error {
    /// The play-only library refused the call.
    #[error(transparent)]
    Policy(#[from] jointppo_policy::Error),
    /// An argument is unusable before the library sees it (null, the wrong length).
    #[error(transparent)]
    Array(#[from] ArrayError),
    /// The handle names no live policy (closed, or never created), or one a panic left unusable.
    #[error("policy {0}")]
    Handle(#[from] HandleError),
}

impl JavaError for Error {
    fn exception_class(&self) -> &'static JNIStr {
        use jointppo_policy::Error as P;
        match self {
            Error::Array(ArrayError::Argument { .. })
            | Error::Policy(P::InvalidArgument { .. } | P::NonFinite { .. }) => ILLEGAL_ARGUMENT,
            Error::Handle(_) => ILLEGAL_STATE,
            Error::Policy(_) | Error::Array(ArrayError::Jni(_)) => JOINTPPO_EXCEPTION,
        }
    }
}

impl From<jni::errors::Error> for Error {
    fn from(e: jni::errors::Error) -> Self {
        Error::Array(ArrayError::Jni(e))
    }
}

type Result<T> = std::result::Result<T, Error>;

static POLICIES: Registry<Policy> = Registry::new();

/// [`java::call`] with this library's errors.
fn call<'local, T: Default>(
    env: &mut EnvUnowned<'local>,
    body: impl FnOnce(&mut Env<'local>) -> Result<T>,
) -> T {
    java::call(env, body)
}

fn with_policy<T>(handle: jlong, f: impl FnOnce(&mut Policy) -> Result<T>) -> Result<T> {
    let id = u64::try_from(handle).map_err(|_| HandleError::NotLive(handle as u64))?;
    POLICIES.with(id, f)
}

/// A policy's size as a Java `int`: a size no Java array can hold is refused, never clamped.
fn java_size(name: &str, size: usize) -> Result<i32> {
    i32::try_from(size).map_err(|_| {
        Error::Policy(jointppo_policy::Error::arg(
            name,
            format!("is {size}, more than a Java array holds ({})", i32::MAX),
        ))
    })
}

/// The sizes `shape` reports: `{obs_dim, n_sub, mask_len}`.
fn java_shape(p: &Policy) -> Result<[i32; 3]> {
    Ok([
        java_size("obs_dim", p.obs_dim())?,
        java_size("n_sub", p.n_sub())?,
        java_size("mask_len", p.mask_len())?,
    ])
}

/// Puts `policy` in the registry: its handle for Java. Refused where Java cannot hold its
/// sizes (see [`java_size`]).
fn register(policy: Policy) -> Result<jlong> {
    java_shape(&policy)?;
    let id = POLICIES.insert(policy)?;
    Ok(i64::try_from(id).map_err(|_| HandleError::Exhausted)?)
}

/// `long load(String path)`: a policy from a policy file or a checkpoint.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_load<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    path: JString<'local>,
) -> jlong {
    call(&mut env, |env| {
        let path = arrays::string(env, "path", &path)?;
        register(Policy::load(Path::new(&path))?)
    })
}

/// `long forMap(long handle, int height, int width)`: a new policy, the same gridnet for a map
/// of that size.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_forMap<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    height: jint,
    width: jint,
) -> jlong {
    call(&mut env, |_| {
        let side = |name: &str, v: jint| {
            usize::try_from(v).map_err(|_| {
                Error::Policy(jointppo_policy::Error::arg(
                    name,
                    format!("is {v}, must be at least 1"),
                ))
            })
        };
        let (height, width) = (side("height", height)?, side("width", width)?);
        register(with_policy(handle, |p| Ok(p.for_map(height, width)?))?)
    })
}

/// `void close(long handle)`: frees the policy; the handle is dead from then on.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_close<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) {
    call(&mut env, |_| {
        let id = u64::try_from(handle).map_err(|_| HandleError::NotLive(handle as u64))?;
        Ok(POLICIES.remove(id)?)
    })
}

/// `int[] shape(long handle)`: `{obs_dim, n_sub, mask_len}`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_shape<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) -> JIntArray<'local> {
    call(&mut env, |env| {
        let dims = with_policy(handle, |p| java_shape(p))?;
        let out = env.new_int_array(dims.len())?;
        out.set_region(env, 0, &dims)?;
        Ok(out)
    })
}

/// `void seed(long handle, long seed)`: restarts the random stream sampling draws from.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_seed<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    seed: jlong,
) {
    call(&mut env, |_| {
        with_policy(handle, |p| {
            p.seed(seed as u64);
            Ok(())
        })
    })
}

/// `void setTemperature(long handle, float t)`: the temperature sampling divides logits by.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_setTemperature<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    temperature: jfloat,
) {
    call(&mut env, |_| {
        with_policy(handle, |p| Ok(p.set_temperature(temperature)?))
    })
}

/// `void act(long handle, float[] obs, boolean[] masks, boolean greedy, float[] actions)`:
/// acts on `obs.length / obs_dim` rows; `actions` must hold `rows * n_sub`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_act<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    obs: JFloatArray<'local>,
    masks: JBooleanArray<'local>,
    greedy: jboolean,
    actions: JFloatArray<'local>,
) {
    call(&mut env, |env| {
        act_into(env, handle, [&obs, &actions], &masks, false, greedy)
    })
}

/// `void actEachMask(long handle, float[] obs, boolean[] masks, boolean greedy, float[] actions)`:
/// one observation, `masks.length / mask_len` mask rows, one forward pass; `actions` must hold
/// `rows * n_sub`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Policy_actEachMask<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    obs: JFloatArray<'local>,
    masks: JBooleanArray<'local>,
    greedy: jboolean,
    actions: JFloatArray<'local>,
) {
    call(&mut env, |env| {
        act_into(env, handle, [&obs, &actions], &masks, true, greedy)
    })
}

/// The body of both acting natives: `obs` and `masks` read, the output `actions` checked
/// first (so that a sampling call that cannot deliver draws nothing from the random stream),
/// then [`Policy::act`] / [`Policy::act_greedy`] on rows of observations, or
/// [`Policy::act_each_mask`] on rows of masks over one observation (`each_mask`).
fn act_into<'local>(
    env: &mut Env<'local>,
    handle: jlong,
    [obs, actions]: [&JFloatArray<'local>; 2],
    masks: &JBooleanArray<'local>,
    each_mask: bool,
    greedy: bool,
) -> Result<()> {
    let obs = arrays::read(env, "obs", obs)?;
    let masks = arrays::read(env, "masks", masks)?;
    let chosen = with_policy(handle, |p| {
        let (values, per_row) = if each_mask {
            (masks.len(), p.mask_len())
        } else {
            (obs.len(), p.obs_dim())
        };
        if per_row > 0 && values > 0 && values % per_row == 0 {
            arrays::check_output(env, "actions", actions, values / per_row * p.n_sub())?;
        }
        Ok(match (each_mask, greedy) {
            (true, _) => p.act_each_mask(&obs, &masks, greedy)?,
            (false, true) => p.act_greedy(&obs, &masks)?,
            (false, false) => p.act(&obs, &masks)?,
        })
    })?;
    Ok(arrays::write(env, "actions", actions, &chosen)?)
}
