//! Asynchronous PPO (the paper's Algorithm 2) over Java environments: the core's in-process
//! runner ([`train_in_process`]) runs its sampler threads and trainer; each sampler steps one
//! `jointppo.BatchEnv` through JNI calls on its own (attached) thread, and the trainer reports
//! every update to a Java listener on the calling thread.

use std::sync::{Arc, Mutex, PoisonError};

use jni::objects::{JFloatArray, JObject, JValue};
use jni::refs::Global;
use jni::{jni_sig, jni_str, Env, JavaVM};
use jointppo::asynchronous::in_process::train_in_process;
use jointppo::asynchronous::sampler::EnvBatch;
use jointppo::envs::VecStep;
use jointppo::{Agent, Config};

use jointppo_bridge::java::error::{Error, Result};

/// The first failure of a Java environment, to rethrow on the calling thread.
type Failure = Arc<Mutex<Option<jni::errors::Error>>>;

/// A `jointppo.BatchEnv` of `n` environments, called from a sampler thread.
struct JavaEnvs {
    vm: JavaVM,
    envs: Global<JObject<'static>>,
    failure: Failure,
    n: usize,
    obs_dim: usize,
    n_sub: usize,
    mask_len: usize,
}

impl JavaEnvs {
    /// Runs `f` on this thread's JNI env; a failure (a Java exception, caught) is kept for the
    /// caller, to rethrow there, and returned as the sampler's error.
    fn try_call<T>(
        &self,
        what: &str,
        f: impl FnOnce(&mut Env, &JObject) -> jni::errors::Result<T>,
    ) -> jointppo::Result<T> {
        self.vm
            .attach_current_thread(|env| f(env, self.envs.as_obj()))
            .map_err(|e| {
                let error = jointppo::Error::State(format!("BatchEnv.{what} failed: {e}"));
                let mut slot = self.failure.lock().unwrap_or_else(PoisonError::into_inner);
                slot.get_or_insert(e);
                error
            })
    }

    /// [`Self::try_call`] for the `EnvBatch` methods that cannot fail: a failure ends the
    /// sampler with a panic, which the runner reports as the sampler's failure.
    fn call<T>(
        &self,
        what: &str,
        f: impl FnOnce(&mut Env, &JObject) -> jni::errors::Result<T>,
    ) -> T {
        self.try_call(what, f).unwrap_or_else(|e| panic!("{e}"))
    }
}

fn floats(env: &Env, array: &JFloatArray, len: usize) -> jni::errors::Result<Vec<f32>> {
    let mut out = vec![0.0; len];
    array.get_region(env, 0, &mut out)?;
    Ok(out)
}

fn bools(
    env: &Env,
    array: &jni::objects::JBooleanArray,
    len: usize,
) -> jni::errors::Result<Vec<bool>> {
    let mut out = vec![false; len];
    array.get_region(env, 0, &mut out)?;
    Ok(out)
}

impl EnvBatch for JavaEnvs {
    fn len(&self) -> usize {
        self.n
    }

    fn reset(&mut self) -> Vec<f32> {
        let len = self.n * self.obs_dim;
        self.call("reset", |env, envs| {
            let obs = env.new_float_array(len)?;
            env.call_method(
                envs,
                jni_str!("reset"),
                jni_sig!("([F)V"),
                &[JValue::Object(&obs)],
            )?;
            floats(env, &obs, len)
        })
    }

    fn masks(&self) -> Vec<bool> {
        let len = self.n * self.mask_len;
        self.call("masks", |env, envs| {
            let masks = env.new_boolean_array(len)?;
            env.call_method(
                envs,
                jni_str!("masks"),
                jni_sig!("([Z)V"),
                &[JValue::Object(&masks)],
            )?;
            bools(env, &masks, len)
        })
    }

    fn step(&mut self, actions: &[f32]) -> jointppo::Result<VecStep> {
        let (n, d) = (self.n, self.obs_dim);
        debug_assert_eq!(actions.len(), n * self.n_sub);
        self.try_call("step", |env, envs| {
            let a = env.new_float_array(actions.len())?;
            a.set_region(env, 0, actions)?;
            let obs = env.new_float_array(n * d)?;
            let rewards = env.new_float_array(n)?;
            let terminated = env.new_boolean_array(n)?;
            let truncated = env.new_boolean_array(n)?;
            let final_obs = env.new_float_array(n * d)?;
            env.call_method(
                envs,
                jni_str!("step"),
                jni_sig!("([F[F[F[Z[Z[F)V"),
                &[
                    JValue::Object(&a),
                    JValue::Object(&obs),
                    JValue::Object(&rewards),
                    JValue::Object(&terminated),
                    JValue::Object(&truncated),
                    JValue::Object(&final_obs),
                ],
            )?;
            Ok(VecStep {
                obs: floats(env, &obs, n * d)?,
                rewards: floats(env, &rewards, n)?,
                terminated: bools(env, &terminated, n)?,
                truncated: bools(env, &truncated, n)?,
                final_obs: floats(env, &final_obs, n * d)?,
            })
        })
    }
}

/// Trains `cfg` asynchronously: sampler `i` steps the `BatchEnv` that `factory.apply(i)`
/// returns; `listener.accept(json)` sees every update (the learner's stats and the update's
/// policy lag and accounting). Returns the trained agent. An exception of a `BatchEnv` is
/// rethrown here once the trainer stops, which (as the core's runner is now) is when no
/// experience came for `async.idle_timeout_s`.
pub fn train(
    env: &mut Env<'_>,
    cfg: Config,
    factory: &JObject,
    listener: &JObject,
) -> Result<Agent> {
    let vm = env.get_java_vm().map_err(Error::Jni)?;
    let factory = env.new_global_ref(factory).map_err(Error::Jni)?;
    let (obs_dim, space) = cfg.spaces()?;
    let (n, n_sub, mask_len) = (cfg.num_envs, space.n_sub(), space.mask_len());
    let failure = Failure::default();
    let make_envs = |i: usize| -> jointppo::Result<Box<dyn EnvBatch>> {
        let envs = vm
            .attach_current_thread(|env| -> jni::errors::Result<_> {
                let index = i32::try_from(i).unwrap_or(i32::MAX);
                let made = env
                    .call_method(
                        factory.as_obj(),
                        jni_str!("apply"),
                        jni_sig!("(I)Ljava/lang/Object;"),
                        &[JValue::Int(index)],
                    )?
                    .l()?;
                env.new_global_ref(&made)
            })
            .map_err(|e| {
                jointppo::Error::State(format!("the BatchEnv factory failed for sampler {i}: {e}"))
            })?;
        Ok(Box::new(JavaEnvs {
            vm: vm.clone(),
            envs,
            failure: failure.clone(),
            n,
            obs_dim,
            n_sub,
            mask_len,
        }))
    };
    let mut java_error = None;
    let mut on_update = |trainer: &jointppo::asynchronous::trainer::Trainer,
                         update: &jointppo::asynchronous::trainer::AsyncUpdate|
     -> jointppo::Result<()> {
        let json =
            serde_json::json!({ "learner": trainer.agent().stats(), "async": update }).to_string();
        let sent = env.with_local_frame(4, |env| -> jni::errors::Result<()> {
            let json = env.new_string(json)?;
            env.call_method(
                listener,
                jni_str!("accept"),
                jni_sig!("(Ljava/lang/Object;)V"),
                &[JValue::Object(&json)],
            )?;
            Ok(())
        });
        sent.map_err(|e| {
            let reason = format!("the update listener failed: {e}");
            java_error = Some(e);
            jointppo::Error::State(reason)
        })
    };
    let trained = train_in_process(cfg, &make_envs, &mut on_update);
    let env_failure = failure
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .take();
    match (trained, java_error, env_failure) {
        (Ok(trainer), _, _) => Ok(trainer.into_agent()),
        // The listener's own exception is still pending: let Java see that one.
        (Err(_), Some(e), _) => Err(Error::Jni(e)),
        // A sampler's Java exception, thrown again here, where the caller can catch it.
        (Err(_), None, Some(jni::errors::Error::CaughtJavaException { exception, .. })) => {
            env.throw(&exception).map_err(Error::Jni)?;
            Err(Error::Jni(jni::errors::Error::JavaException))
        }
        (Err(e), None, Some(cause)) => Err(Error::internal(format!(
            "asynchronous training: {e}: {cause}"
        ))),
        (Err(e), None, None) => Err(e.into()),
    }
}
