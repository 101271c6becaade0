//! A whole PPO agent behind a `JpAgent*` handle, for callers who own the environment loop:
//! `act -> step the environments -> observe`, and training happens inside, as configured.
//!
//! Thread safety (every `jp_agent_*` function, and each says so in the header): callable from
//! any thread. Calls on one agent are serialised by its lock, so they never race, but their
//! order is still the caller's to get right. Different agents run in parallel; they share
//! libtorch's thread pool, whose size the last created agent's `torch_threads` sets.

use std::ffi::c_char;

use jointppo::torch::policy::ActOutput;
use jointppo::{ActionSpace, LossKind};
use jointppo_bridge::c::args;
use jointppo_bridge::c::error::{guard, Error, Result};
use jointppo_bridge::c::handle::Handles;

/// A PPO agent, opaque to C: only ever seen as a `JpAgent*` handle.
pub struct Agent {
    _opaque: [u8; 0],
}

/// Live agents behind `JpAgent*` handles: ids, never addresses, so a freed handle, a double
/// free or a made-up value is `JP_ERR_INVALID_HANDLE` and never dereferenced; an agent whose
/// call panicked is refused afterwards (`JP_ERR_INTERNAL`), but can be freed.
static AGENTS: Handles<jointppo::Agent, Agent> = Handles::new("agent");

/// Runs `f` on the agent of `handle`, holding its lock: calls on one agent are serialised.
pub fn with_agent<R>(
    handle: *const Agent,
    f: impl FnOnce(&mut jointppo::Agent) -> Result<R>,
) -> Result<R> {
    AGENTS.with(handle, f)
}

/// The shapes of an agent's inputs and outputs: what its buffers must hold.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AgentInfo {
    /// Environments stepped in lockstep: the rows of every batch.
    pub num_envs: usize,
    /// Values per observation.
    pub obs_dim: usize,
    /// Sub-actions per action (action dimensions, or discrete heads).
    pub n_sub: usize,
    /// Mask bytes per environment (0 for continuous actions).
    pub mask_len: usize,
    /// 1 for discrete heads, 0 for continuous actions.
    pub discrete: i32,
}

/// Statistics of one PPO update, averaged over its minibatches.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean clipped surrogate loss (the policy term).
    pub policy_loss: f32,
    /// Mean value loss (the critic term, before `vf_coef`).
    pub value_loss: f32,
    /// Mean entropy of the policy's distribution.
    pub entropy: f32,
    /// Approximate KL divergence between the rollout's and the updated policy.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_frac: f32,
    /// Fractions of samples and elements whose gradient clipping did not cut, under the
    /// configured loss kind.
    pub unclipped_sample_frac: f32,
    /// Fraction of elements (sub-actions) whose gradient clipping did not cut.
    pub unclipped_element_frac: f32,
    /// The same under each loss kind, indexed by `JP_LOSS_*` (same eps, w and dual clip).
    pub unclipped_sample_frac_by_kind: [f32; 4],
    /// The element fractions under each loss kind, indexed by `JP_LOSS_*`.
    pub unclipped_element_frac_by_kind: [f32; 4],
    /// Explained variance of the value predictions against the returns (1 is perfect).
    pub explained_variance: f32,
    /// Gradient norm before clipping, averaged over the minibatches.
    pub grad_norm: f32,
    /// Learning rate of the update (after annealing).
    pub lr: f64,
    /// Epochs run (fewer than configured when `target_kl` stopped them).
    pub epochs: u64,
}

/// Monitoring counters of an agent, and its latest update's statistics.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AgentStats {
    /// Environment steps observed in training mode.
    pub global_step: u64,
    /// PPO updates run.
    pub updates: u64,
    /// Episodes ended (terminated or truncated).
    pub episodes: u64,
    /// Mean return and length of the episodes that ended during the latest rollout (NaN before
    /// any ended).
    pub episodic_return_mean: f32,
    /// Mean length, in steps, of the same episodes (NaN before any ended).
    pub episodic_length_mean: f32,
    /// All zero until the first update.
    pub last_update: UpdateStats,
}

impl From<&jointppo::Agent> for AgentInfo {
    fn from(agent: &jointppo::Agent) -> Self {
        let space = agent.action_space();
        AgentInfo {
            num_envs: agent.config().num_envs,
            obs_dim: agent.obs_dim(),
            n_sub: space.n_sub(),
            mask_len: space.mask_len(),
            discrete: matches!(space, ActionSpace::Discrete(_)) as i32,
        }
    }
}

impl From<&jointppo::Stats> for AgentStats {
    fn from(s: &jointppo::Stats) -> Self {
        let u = &s.last_update;
        let mut sample_by_kind = [0.0; 4];
        let mut element_by_kind = [0.0; 4];
        for (k, kind) in LossKind::ALL.iter().enumerate() {
            if let Some(frac) = u.unclipped_by_kind.get(kind) {
                sample_by_kind[k] = frac.sample_frac;
                element_by_kind[k] = frac.element_frac;
            }
        }
        AgentStats {
            global_step: s.global_step,
            updates: s.updates,
            episodes: s.episodes,
            episodic_return_mean: s.episodic_return_mean,
            episodic_length_mean: s.episodic_length_mean,
            last_update: UpdateStats {
                policy_loss: u.policy_loss,
                value_loss: u.value_loss,
                entropy: u.entropy,
                approx_kl: u.approx_kl,
                clip_frac: u.clip_frac,
                unclipped_sample_frac: u.unclipped_sample_frac,
                unclipped_element_frac: u.unclipped_element_frac,
                unclipped_sample_frac_by_kind: sample_by_kind,
                unclipped_element_frac_by_kind: element_by_kind,
                explained_variance: u.explained_variance,
                grad_norm: u.grad_norm,
                lr: u.lr,
                epochs: u.epochs as u64,
            },
        }
    }
}

/// Registers `agent` and writes its handle to `agent_out`.
///
/// # Safety
/// `agent_out` must have passed [`args::out`].
unsafe fn publish(agent: jointppo::Agent, agent_out: *mut *mut Agent) -> Result<()> {
    let handle = AGENTS.insert(agent)?;
    // SAFETY: checked non-NULL and aligned by the caller.
    unsafe { agent_out.write(handle) };
    Ok(())
}

/// Creates an agent from a TOML configuration, the same document as the CLI's (`seed`,
/// `total_timesteps`, `num_envs`, `num_steps`, `[ppo]`, `[loss]`, `[network]`, and, without an
/// `[env]` table, `obs_dim` and an `[action]` table), and writes its handle to `*agent_out`.
///
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_ARGUMENT` (text not UTF-8),
/// `JP_ERR_INVALID_CONFIG` (the message names the key path). `*agent_out` is written only on
/// success. Free the agent with `jp_agent_free`.
///
/// Thread-safe. It sets libtorch's thread count, which is process-wide, to the config's
/// `torch_threads` (default 1).
///
/// # Safety
/// `config_toml` must be a NUL-terminated string; `agent_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_agent_new(
    config_toml: *const c_char,
    agent_out: *mut *mut Agent,
) -> i32 {
    guard("jp_agent_new", || {
        // SAFETY: the caller promises a NUL-terminated string.
        let text = unsafe { args::text("config_toml", config_toml) }?;
        args::out("agent_out", agent_out)?;
        let cfg = jointppo::Config::from_toml_with_overrides(text, &[])?;
        // SAFETY: `agent_out` is checked above.
        unsafe { publish(jointppo::Agent::new(cfg)?, agent_out) }
    })
}

/// Loads an agent saved by `jp_agent_save` (its config, weights, optimiser, normalisers and
/// any partial rollout: training continues exactly) and writes its handle to `*agent_out`.
///
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_IO`, `JP_ERR_CHECKPOINT` (also a file of format
/// version 1, which has no checksum: `jointppo upgrade` rewrites one you trust). `*agent_out`
/// is written only on success. Thread-safe, and sets libtorch's thread count as `jp_agent_new`
/// does.
///
/// # Safety
/// `path` must be a NUL-terminated string; `agent_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_agent_load(path: *const c_char, agent_out: *mut *mut Agent) -> i32 {
    guard("jp_agent_load", || {
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { args::path("path", path) }?;
        args::out("agent_out", agent_out)?;
        // SAFETY: `agent_out` is checked above.
        unsafe { publish(jointppo::Agent::load(path)?, agent_out) }
    })
}

/// Frees an agent. NULL is a no-op returning `JP_OK`, as for `free`; a handle that is not live
/// (freed already) is `JP_ERR_INVALID_HANDLE`. Thread-safe: a call another thread is making
/// with the agent finishes first; later calls with the handle are `JP_ERR_INVALID_HANDLE`.
#[no_mangle]
pub extern "C" fn jp_agent_free(agent: *mut Agent) -> i32 {
    guard("jp_agent_free", || {
        if agent.is_null() {
            return Ok(());
        }
        AGENTS.remove(agent)
    })
}

/// Writes the agent's shapes to `*info_out`.
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
///
/// # Safety
/// `info_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_agent_info(agent: *const Agent, info_out: *mut AgentInfo) -> i32 {
    guard("jp_agent_info", || {
        args::out("info_out", info_out)?;
        let info = with_agent(agent, |a| Ok(AgentInfo::from(&*a)))?;
        // SAFETY: checked non-NULL and aligned above.
        unsafe { info_out.write(info) };
        Ok(())
    })
}

/// An output array of `act`: its length must be `expected`; NULL skips an optional one.
fn check_output(
    name: &str,
    ptr: *mut f32,
    len: usize,
    expected: usize,
    shape: &str,
    required: bool,
) -> Result<()> {
    if ptr.is_null() && !required {
        return Ok(());
    }
    if len != expected {
        return Err(Error::arg(
            &format!("{name}_len"),
            format!("is {len}, expected {shape} = {expected}"),
        ));
    }
    args::check_array(name, ptr.cast_const(), len)
}

/// Copies `values` to the output array at `ptr` (checked by [`check_output`]), if given.
///
/// # Safety
/// A non-NULL `ptr` must point to `values.len()` writable floats.
unsafe fn write_output(name: &str, ptr: *mut f32, values: &[f32]) -> Result<()> {
    if !ptr.is_null() {
        // SAFETY: forwarded from the caller.
        unsafe { args::slice_mut(name, ptr, values.len()) }?.copy_from_slice(values);
    }
    Ok(())
}

/// The caller's arrays of one `act` call, each a pointer and its length.
struct ActArrays {
    rows: usize,
    obs: *const f32,
    obs_len: usize,
    masks: *const u8,
    masks_len: usize,
    actions: *mut f32,
    actions_len: usize,
    logp: *mut f32,
    logp_len: usize,
    values: *mut f32,
    values_len: usize,
}

/// The body shared by `jp_agent_act` and `jp_agent_act_greedy`, which differ in `policy`.
///
/// # Safety
/// Every non-NULL pointer of `arrays` must point to as many elements as its length says.
unsafe fn act(
    function: &str,
    agent: *mut Agent,
    arrays: ActArrays,
    policy: impl FnOnce(&mut jointppo::Agent, &[f32], &[bool]) -> jointppo::Result<ActOutput>,
) -> i32 {
    guard(function, || {
        // SAFETY: the caller promises arrays of these lengths.
        let obs = unsafe { args::slice("obs", arrays.obs, arrays.obs_len) }?;
        let masks = unsafe { args::flags("masks", arrays.masks, arrays.masks_len) }?;
        with_agent(agent, |a| {
            let info = AgentInfo::from(&*a);
            let rows = arrays.rows;
            args::rows_len("obs", arrays.obs_len, rows, info.obs_dim, "obs_dim")?;
            args::rows_len("masks", arrays.masks_len, rows, info.mask_len, "mask_len")?;
            let per_sub = args::product("rows x n_sub", rows, info.n_sub)?;
            let sub_shape = "rows x n_sub";
            check_output(
                "actions",
                arrays.actions,
                arrays.actions_len,
                per_sub,
                sub_shape,
                true,
            )?;
            check_output(
                "logp",
                arrays.logp,
                arrays.logp_len,
                per_sub,
                sub_shape,
                false,
            )?;
            check_output(
                "values",
                arrays.values,
                arrays.values_len,
                rows,
                "rows",
                false,
            )?;
            let out = policy(a, obs, masks)?;
            // SAFETY: checked above; the outputs are written after the inputs were last read.
            unsafe {
                write_output("actions", arrays.actions, &out.actions)?;
                write_output("logp", arrays.logp, &out.logp)?;
                write_output("values", arrays.values, &out.values)
            }
        })
    })
}

/// Samples actions for `rows` observations.
///
/// - `obs`: `rows * obs_dim` floats, row-major.
/// - `masks`: `rows * mask_len` bytes, 1 = legal, 0 = masked out (NULL and 0 for continuous
///   actions); see the action space of the config for the layout.
/// - `actions`: receives `rows * n_sub` floats (discrete choices as whole numbers).
/// - `logp`: NULL, or receives the `rows * n_sub` log-probabilities of the sub-actions (0 for
///   inactive ones).
/// - `values`: NULL, or receives the `rows` critic values.
///
/// In training mode (the default) `rows` must be `num_envs`, and the step is recorded and
/// must be followed by `jp_agent_observe` (which trains once a rollout is full). Out of
/// training mode any number of rows is acted on and nothing is recorded.
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_HANDLE`, `JP_ERR_INVALID_ARGUMENT` (a length
/// that does not fit the agent, a mask byte other than 0 or 1), `JP_ERR_NON_FINITE`,
/// `JP_ERR_INVALID_STATE` (act twice without observe). Nothing is written on failure.
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
///
/// # Safety
/// Every non-NULL pointer must point to as many elements as its length says.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn jp_agent_act(
    agent: *mut Agent,
    rows: usize,
    obs: *const f32,
    obs_len: usize,
    masks: *const u8,
    masks_len: usize,
    actions: *mut f32,
    actions_len: usize,
    logp: *mut f32,
    logp_len: usize,
    values: *mut f32,
    values_len: usize,
) -> i32 {
    let arrays = ActArrays {
        rows,
        obs,
        obs_len,
        masks,
        masks_len,
        actions,
        actions_len,
        logp,
        logp_len,
        values,
        values_len,
    };
    // SAFETY: forwarded from the caller.
    unsafe {
        act("jp_agent_act", agent, arrays, |a, obs, masks| {
            a.act(obs, masks)
        })
    }
}

/// Like `jp_agent_act`, but takes the most likely action (Gaussian mean, most likely legal
/// choice) for any number of rows and records nothing, in either mode: for evaluation and
/// play. Needs no `jp_agent_observe` after it.
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
///
/// # Safety
/// As for `jp_agent_act`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn jp_agent_act_greedy(
    agent: *mut Agent,
    rows: usize,
    obs: *const f32,
    obs_len: usize,
    masks: *const u8,
    masks_len: usize,
    actions: *mut f32,
    actions_len: usize,
    logp: *mut f32,
    logp_len: usize,
    values: *mut f32,
    values_len: usize,
) -> i32 {
    let arrays = ActArrays {
        rows,
        obs,
        obs_len,
        masks,
        masks_len,
        actions,
        actions_len,
        logp,
        logp_len,
        values,
        values_len,
    };
    // SAFETY: forwarded from the caller.
    unsafe {
        act("jp_agent_act_greedy", agent, arrays, |a, obs, masks| {
            a.act_greedy(obs, masks)
        })
    }
}

/// Reports the outcome of the last `jp_agent_act`, per environment (`num_envs` of each): the
/// reward, whether the episode terminated (bytes 0/1), whether a time limit truncated it
/// (bytes 0/1). `next_obs`: `num_envs * obs_dim` floats, the observations the next `act` will
/// see (an update that completes a rollout bootstraps from them). `final_obs`: NULL, or
/// `num_envs * obs_dim` floats, the last observation of the truncated episodes (other rows are
/// ignored), to bootstrap them from. Reset your environments that ended before the next `act`.
///
/// In training mode, once `num_steps` steps are observed this call runs a PPO update and
/// writes 1 to `*updated_out` (else 0; `updated_out` may be NULL).
///
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_HANDLE`, `JP_ERR_INVALID_ARGUMENT`,
/// `JP_ERR_NON_FINITE`, `JP_ERR_INVALID_STATE` (no `act` before it, in training mode; or the
/// update refused, e.g. for returns beyond f32: the weights and optimiser stay as they were,
/// the rollout it could not train on is dropped and the agent goes on, `act` next).
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
///
/// # Safety
/// Every non-NULL pointer must point to as many elements as stated; a non-NULL
/// `updated_out` to writable memory.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn jp_agent_observe(
    agent: *mut Agent,
    rewards: *const f32,
    terminated: *const u8,
    truncated: *const u8,
    num_envs: usize,
    next_obs: *const f32,
    next_obs_len: usize,
    final_obs: *const f32,
    final_obs_len: usize,
    updated_out: *mut i32,
) -> i32 {
    guard("jp_agent_observe", || {
        // SAFETY: the caller promises arrays of these lengths.
        let rewards = unsafe { args::slice("rewards", rewards, num_envs) }?;
        let terminated = unsafe { args::flags("terminated", terminated, num_envs) }?;
        let truncated = unsafe { args::flags("truncated", truncated, num_envs) }?;
        let next_obs = unsafe { args::slice("next_obs", next_obs, next_obs_len) }?;
        let final_obs = unsafe { args::optional_slice("final_obs", final_obs, final_obs_len) }?;
        if !updated_out.is_null() {
            args::out("updated_out", updated_out)?;
        }
        let updated = with_agent(agent, |a| {
            Ok(a.observe(rewards, terminated, truncated, next_obs, final_obs)?)
        })?;
        if !updated_out.is_null() {
            // SAFETY: checked non-NULL and aligned above.
            unsafe { updated_out.write(updated as i32) };
        }
        Ok(())
    })
}

/// `training` 1 (the default): `act` records experience and `observe` trains. 0: the agent
/// only acts (sampling, on any number of rows), and `observe` only counts episodes. Any other value is `JP_ERR_INVALID_ARGUMENT`.
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
#[no_mangle]
pub extern "C" fn jp_agent_set_training(agent: *mut Agent, training: i32) -> i32 {
    guard("jp_agent_set_training", || {
        let training = args::flag("training", training)?;
        with_agent(agent, |a| {
            a.set_training(training);
            Ok(())
        })
    })
}

/// Saves the agent to `path` (a `.safetensors` file, loadable with `jp_agent_load`), at any
/// point between calls (a step awaiting its `observe` is saved with it).
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_HANDLE`, `JP_ERR_IO` (also a `path` that is a
/// directory or a device: nothing is written there).
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
///
/// # Safety
/// `path` must be a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn jp_agent_save(agent: *const Agent, path: *const c_char) -> i32 {
    guard("jp_agent_save", || {
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { args::path("path", path) }?;
        with_agent(agent, |a| Ok(a.save(path)?))
    })
}

/// Writes the agent's counters and latest update statistics to `*stats_out`.
/// Thread-safe; calls on one agent are serialised (a second caller waits for the first).
///
/// # Safety
/// `stats_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_agent_stats(agent: *const Agent, stats_out: *mut AgentStats) -> i32 {
    guard("jp_agent_stats", || {
        args::out("stats_out", stats_out)?;
        let stats = with_agent(agent, |a| Ok(AgentStats::from(a.stats())))?;
        // SAFETY: checked non-NULL and aligned above.
        unsafe { stats_out.write(stats) };
        Ok(())
    })
}
