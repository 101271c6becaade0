//! The native methods of `jointppo.Native` (java/src/main/java/jointppo/Native.java), one per
//! Agent call. Plumbing only: arguments are copied in, the core does the work and the checks,
//! results are copied out. Every body runs inside the bridge's `call`, which catches panics and
//! throws errors, so whatever Java passes, the JVM gets a value or an exception.

use std::path::Path;

use jni::objects::{JBooleanArray, JClass, JFloatArray, JIntArray, JObject, JObjectArray, JString};
use jni::refs::Reference;
use jni::sys::{jboolean, jfloat, jint, jlong};
use jni::{Env, EnvUnowned};
use jointppo::{Agent, Config};
use jointppo_bridge::java::arrays;
use jointppo_bridge::java::error::{call, Error, Result};
use jointppo_bridge::java::handle::Handles;

use crate::async_training;

/// Live agents behind Java handles; each call holds only its own agent's lock.
static AGENTS: Handles<Agent> = Handles::new("agent");

/// `long create(String configToml, String[] overrides)`: a new agent from a TOML config with
/// `key.path=value` overrides applied.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_create<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    config_toml: JString<'local>,
    overrides: JObjectArray<'local, JString<'local>>,
) -> jlong {
    call(&mut env, |env| {
        let text = arrays::string(env, "configToml", &config_toml)?;
        let overrides = arrays::strings(env, "overrides", &overrides)?;
        let cfg = Config::from_toml_with_overrides(&text, &overrides)?;
        AGENTS.insert(Agent::new(cfg)?)
    })
}

/// `long trainAsync(String configToml, String[] overrides, IntFunction<BatchEnv> envsOfSampler,
/// Consumer<String> onUpdate)`: trains asynchronously (the config's `[async]` table) and
/// returns the trained agent; blocks until the run ends.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_trainAsync<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    config_toml: JString<'local>,
    overrides: JObjectArray<'local, JString<'local>>,
    envs_of_sampler: JObject<'local>,
    on_update: JObject<'local>,
) -> jlong {
    call(&mut env, |env| {
        let text = arrays::string(env, "configToml", &config_toml)?;
        let overrides = arrays::strings(env, "overrides", &overrides)?;
        for (name, object) in [
            ("envsOfSampler", &envs_of_sampler),
            ("onUpdate", &on_update),
        ] {
            if object.is_null() {
                return Err(Error::argument(name, "is null"));
            }
        }
        let cfg = Config::from_toml_with_overrides(&text, &overrides)?;
        let agent = async_training::train(env, cfg, &envs_of_sampler, &on_update)?;
        AGENTS.insert(agent)
    })
}

/// `long load(String path, String[] overrides)`: an agent from a checkpoint written by `save`,
/// its config changed by `key.path=value` overrides (hyperparameters only).
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_load<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    path: JString<'local>,
    overrides: JObjectArray<'local, JString<'local>>,
) -> jlong {
    call(&mut env, |env| {
        let path = arrays::string(env, "path", &path)?;
        let overrides = arrays::strings(env, "overrides", &overrides)?;
        AGENTS.insert(Agent::load_overriding(Path::new(&path), &overrides)?.0)
    })
}

/// `void save(long handle, String path)`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_save<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    path: JString<'local>,
) {
    call(&mut env, |env| write_file(env, handle, &path, Agent::save))
}

/// `void exportPolicy(long handle, String path)`: the agent's policy file (for `jointppo.Policy`).
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_exportPolicy<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    path: JString<'local>,
) {
    call(&mut env, |env| {
        write_file(env, handle, &path, Agent::export_policy)
    })
}

/// The body of both natives that write the agent to `path`: a checkpoint (`save`) or its
/// policy file (`exportPolicy`).
fn write_file<'local>(
    env: &mut Env<'local>,
    handle: jlong,
    path: &JString<'local>,
    write: fn(&Agent, &Path) -> jointppo::Result<()>,
) -> Result<()> {
    let path = arrays::string(env, "path", path)?;
    AGENTS.with(handle, |agent| Ok(write(agent, Path::new(&path))?))
}

/// `void close(long handle)`: frees the agent; the handle is dead from then on.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_close<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) {
    call(&mut env, |_| AGENTS.remove(handle))
}

/// `int[] shape(long handle)`: `{num_envs, obs_dim, n_sub, mask_len}`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_shape<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) -> JIntArray<'local> {
    call(&mut env, |env| {
        let dims = AGENTS.with(handle, |agent| {
            let space = agent.action_space();
            Ok([
                agent.config().num_envs,
                agent.obs_dim(),
                space.n_sub(),
                space.mask_len(),
            ])
        })?;
        let dims = dims
            .iter()
            .map(|&d| jint::try_from(d).map_err(|_| Error::argument("shape", "too large")))
            .collect::<Result<Vec<jint>>>()?;
        arrays::ints(env, &dims)
    })
}

/// `void act(long handle, float[] obs, boolean[] masks, boolean greedy, float[] actions,
/// float[] logp, float[] values)`: acts on `obs.length / obs_dim` rows and fills the three
/// output arrays (`[rows * n_sub]`, `[rows * n_sub]`, `[rows]`). A training agent samples
/// `num_envs` rows and records the step; greedy acting, or an agent out of training mode, any
/// number (a bot acts on one).
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)] // the shape of the Java method
pub extern "system" fn Java_jointppo_Native_act<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    obs: JFloatArray<'local>,
    masks: JBooleanArray<'local>,
    greedy: jboolean,
    actions_out: JFloatArray<'local>,
    logp_out: JFloatArray<'local>,
    values_out: JFloatArray<'local>,
) {
    call(&mut env, |env| {
        let obs = arrays::read(env, "obs", &obs)?;
        let masks = arrays::read(env, "masks", &masks)?;
        let out = AGENTS.with(handle, |agent| {
            // The outputs are checked first: a training agent records the step it acts, and a
            // copy that failed afterwards would leave it waiting for an observe.
            // (Observations that are not whole rows are the core's to refuse, before recording.)
            let d = agent.obs_dim();
            if obs.len() % d == 0 {
                let (rows, k) = (obs.len() / d, agent.action_space().n_sub());
                arrays::check_output(env, "actions", &actions_out, rows * k)?;
                arrays::check_output(env, "logp", &logp_out, rows * k)?;
                arrays::check_output(env, "values", &values_out, rows)?;
            }
            Ok(if greedy {
                agent.act_greedy(&obs, &masks)?
            } else {
                agent.act(&obs, &masks)?
            })
        })?;
        arrays::write(env, "actions", &actions_out, &out.actions)?;
        arrays::write(env, "logp", &logp_out, &out.logp)?;
        arrays::write(env, "values", &values_out, &out.values)
    })
}

/// `boolean observe(long handle, float[] rewards, boolean[] terminated, boolean[] truncated,
/// float[] nextObs, float[] finalObs)`; `finalObs` may be null. Returns whether a PPO update
/// ran (it does once a rollout is full).
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)] // the shape of the Java method
pub extern "system" fn Java_jointppo_Native_observe<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    rewards: JFloatArray<'local>,
    terminated: JBooleanArray<'local>,
    truncated: JBooleanArray<'local>,
    next_obs: JFloatArray<'local>,
    final_obs: JFloatArray<'local>,
) -> jboolean {
    call(&mut env, |env| {
        let rewards = arrays::read(env, "rewards", &rewards)?;
        let terminated = arrays::read(env, "terminated", &terminated)?;
        let truncated = arrays::read(env, "truncated", &truncated)?;
        let next_obs = arrays::read(env, "nextObs", &next_obs)?;
        let final_obs = arrays::read_optional(env, "finalObs", &final_obs)?;
        AGENTS.with(handle, |agent| {
            Ok(agent.observe(
                &rewards,
                &terminated,
                &truncated,
                &next_obs,
                final_obs.as_deref(),
            )?)
        })
    })
}

/// `float imitate(long handle, float[] obs, boolean[] masks, float[] actions, int epochs,
/// int minibatch)`: behaviour cloning on another player's actions; returns the loss after it.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)] // the shape of the Java method
pub extern "system" fn Java_jointppo_Native_imitate<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    obs: JFloatArray<'local>,
    masks: JBooleanArray<'local>,
    actions: JFloatArray<'local>,
    epochs: jint,
    minibatch: jint,
) -> jfloat {
    call(&mut env, |env| {
        let obs = arrays::read(env, "obs", &obs)?;
        let masks = arrays::read(env, "masks", &masks)?;
        let actions = arrays::read(env, "actions", &actions)?;
        let epochs = arrays::count("epochs", epochs)?;
        let minibatch = arrays::count("minibatch", minibatch)?;
        AGENTS.with(handle, |agent| {
            Ok(agent.imitate(&obs, &masks, &actions, epochs, minibatch)?)
        })
    })
}

/// `void setTraining(long handle, boolean training)`.
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_setTraining<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
    training: jboolean,
) {
    call(&mut env, |_| {
        AGENTS.with(handle, |agent| {
            agent.set_training(training);
            Ok(())
        })
    })
}

/// `String statsJson(long handle)`: the agent's `Stats` as JSON (NaN written as null).
#[unsafe(no_mangle)]
pub extern "system" fn Java_jointppo_Native_statsJson<'local>(
    mut env: EnvUnowned<'local>,
    _class: JClass<'local>,
    handle: jlong,
) -> JString<'local> {
    call(&mut env, |env| {
        let json = AGENTS.with(handle, |agent| {
            serde_json::to_string(agent.stats())
                .map_err(|e| jointppo::Error::State(e.to_string()).into())
        })?;
        env.new_string(json).map_err(Error::Jni)
    })
}
