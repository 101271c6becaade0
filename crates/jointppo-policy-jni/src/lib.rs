//! The play-only JNI library of jointppo: the native methods of `jointppo.PolicyNative`
//! (java/src/main/java/jointppo/PolicyNative.java, behind `jointppo.Policy`) over
//! [`jointppo_policy::Policy`], without libtorch. Policies live behind the bridge's handles and
//! Java holds their ids; every native call runs in the bridge's guard, which catches panics and
//! throws errors as the exceptions `jointppo.Agent` documents (`jointppo_bridge::java`):
//! `IllegalArgumentException` for a bad argument, `IllegalStateException` for a closed handle,
//! `JointPpoException` for the rest (files).

#![warn(missing_docs)]

use std::path::Path;

use jni::objects::{JBooleanArray, JClass, JFloatArray, JIntArray, JString};
use jni::sys::{jboolean, jfloat, jint, jlong};
use jni::{Env, EnvUnowned};
use jointppo_bridge::java::arrays;
use jointppo_bridge::java::error::{call, Result};
use jointppo_bridge::java::handle::Handles;
use jointppo_policy::Policy;

static POLICIES: Handles<Policy> = Handles::new("policy");

/// A policy's size as a Java `int`: a size no Java array can hold is refused, never clamped.
fn java_size(name: &str, size: usize) -> Result<i32> {
    i32::try_from(size).map_err(|_| {
        jointppo_policy::Error::arg(
            name,
            format!("is {size}, more than a Java array holds ({})", i32::MAX),
        )
        .into()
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
    POLICIES.insert(policy)
}

/// `long load(String path)`: a policy from a policy file or a checkpoint.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_PolicyNative_load<'local>(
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
pub extern "system" fn Java_jointppo_PolicyNative_forMap<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    height: jint,
    width: jint,
) -> jlong {
    call(&mut env, |_| {
        let (height, width) = (
            arrays::count("height", height)?,
            arrays::count("width", width)?,
        );
        register(POLICIES.with(handle, |p| Ok(p.for_map(height, width)?))?)
    })
}

/// `void close(long handle)`: frees the policy; the handle is dead from then on.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_PolicyNative_close<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) {
    call(&mut env, |_| POLICIES.remove(handle))
}

/// `int[] shape(long handle)`: `{obs_dim, n_sub, mask_len}`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_PolicyNative_shape<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) -> JIntArray<'local> {
    call(&mut env, |env| {
        let dims = POLICIES.with(handle, |p| java_shape(p))?;
        arrays::ints(env, &dims)
    })
}

/// `void seed(long handle, long seed)`: restarts the random stream sampling draws from.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_PolicyNative_seed<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    seed: jlong,
) {
    call(&mut env, |_| {
        POLICIES.with(handle, |p| {
            p.seed(seed as u64);
            Ok(())
        })
    })
}

/// `void setTemperature(long handle, float t)`: the temperature sampling divides logits by.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_PolicyNative_setTemperature<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    temperature: jfloat,
) {
    call(&mut env, |_| {
        POLICIES.with(handle, |p| Ok(p.set_temperature(temperature)?))
    })
}

/// `void act(long handle, float[] obs, boolean[] masks, boolean greedy, float[] actions)`:
/// acts on `obs.length / obs_dim` rows; `actions` must hold `rows * n_sub`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_PolicyNative_act<'local>(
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
pub extern "system" fn Java_jointppo_PolicyNative_actEachMask<'local>(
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
    let chosen = POLICIES.with(handle, |p| {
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
    arrays::write(env, "actions", actions, &chosen)
}
