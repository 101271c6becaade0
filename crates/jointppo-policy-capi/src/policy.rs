//! A trained policy behind a `JpPolicy*` handle, for acting only (no libtorch): load a policy
//! file (`jointppo export`) or a checkpoint, then act on any number of rows, sampled or greedy.
//!
//! Thread safety (every `jp_policy_*` function, and each says so in the header): callable from
//! any thread. Calls on one policy are serialised by its lock; different policies act in
//! parallel.

use std::ffi::c_char;

use jointppo_bridge::c::handle::Handles;
use jointppo_bridge::c::{args, error::guard};
use jointppo_policy::ActionSpace;

/// A trained policy for acting, opaque to C: only ever seen as a `JpPolicy*` handle.
pub struct Policy {
    _opaque: [u8; 0],
}

static POLICIES: Handles<jointppo_policy::Policy, Policy> = Handles::new("policy");

/// The shapes of a policy's inputs and outputs: what its buffers must hold per row.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PolicyInfo {
    /// Values per observation.
    pub obs_dim: usize,
    /// Sub-actions per action (action dimensions, or discrete heads).
    pub n_sub: usize,
    /// Mask bytes per row (0 for continuous actions).
    pub mask_len: usize,
    /// 1 for discrete heads, 0 for continuous actions.
    pub discrete: i32,
}

impl From<&jointppo_policy::Policy> for PolicyInfo {
    fn from(p: &jointppo_policy::Policy) -> Self {
        PolicyInfo {
            obs_dim: p.obs_dim(),
            n_sub: p.n_sub(),
            mask_len: p.mask_len(),
            discrete: matches!(p.action_space(), ActionSpace::Discrete(_)) as i32,
        }
    }
}

/// Loads a policy file written by `jointppo export` (or the acting part of a checkpoint that
/// `jp_agent_save` or the CLI wrote) and writes its handle to `*policy_out`. Its random stream
/// starts from seed 0 (see `jp_policy_seed`). It checks what `jp_agent_load` checks of the
/// parts both read: a file of format version 1 (no checksum) is refused until `jointppo
/// upgrade` rewrites it; a log-std beyond ±20 and observation statistics that disagree with
/// the config's `ppo.norm_obs` are refused.
///
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_IO` (no such file, unreadable),
/// `JP_ERR_CHECKPOINT` (not a policy file or checkpoint, corrupted, version 1 or unknown,
/// tensors of the wrong shape or not finite; the message says which), `JP_ERR_INVALID_CONFIG`.
/// `*policy_out` is written only on success. Free the policy with `jp_policy_free`.
/// Thread-safe.
///
/// # Safety
/// `path` must be a NUL-terminated string; `policy_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_policy_load(path: *const c_char, policy_out: *mut *mut Policy) -> i32 {
    guard("jp_policy_load", || {
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { args::path("path", path) }?;
        args::out("policy_out", policy_out)?;
        let handle = POLICIES.insert(jointppo_policy::Policy::load(path)?)?;
        // SAFETY: checked non-NULL and aligned above.
        unsafe { policy_out.write(handle) };
        Ok(())
    })
}

/// The same policy for a microRTS-style map of `height x width` cells, as a new policy written
/// to `*policy_out`: a gridnet's weights (`network.kind = "gridnet"`) do not depend on the map
/// size, so a model trained on one map plays another (observations of that map's size, its
/// cells as the entity head's choices; `jp_policy_info` gives the new shapes). `policy` is left
/// as it was. Free the new policy with `jp_policy_free`.
///
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_HANDLE`, `JP_ERR_INVALID_ARGUMENT` (not a
/// gridnet, a policy that normalises observations per cell of its own map, `height` or `width`
/// 0, a map too large: acting on one observation of it would take more than half of the
/// machine's memory). `*policy_out` is written only on success. Thread-safe.
///
/// # Safety
/// `policy_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_policy_for_map(
    policy: *const Policy,
    height: usize,
    width: usize,
    policy_out: *mut *mut Policy,
) -> i32 {
    guard("jp_policy_for_map", || {
        args::out("policy_out", policy_out)?;
        let resized = POLICIES.with(policy, |p| Ok(p.for_map(height, width)?))?;
        let handle = POLICIES.insert(resized)?;
        // SAFETY: checked non-NULL and aligned above.
        unsafe { policy_out.write(handle) };
        Ok(())
    })
}

/// Frees a policy. NULL is a no-op returning `JP_OK`, as for `free`; a handle that is not live
/// (freed already) is `JP_ERR_INVALID_HANDLE`. Thread-safe: a call another thread is making
/// with the policy finishes first; later calls with the handle are `JP_ERR_INVALID_HANDLE`.
#[no_mangle]
pub extern "C" fn jp_policy_free(policy: *mut Policy) -> i32 {
    guard("jp_policy_free", || {
        if policy.is_null() {
            return Ok(());
        }
        POLICIES.remove(policy)
    })
}

/// Writes the policy's shapes to `*info_out`. Thread-safe.
///
/// # Safety
/// `info_out` must point to writable memory.
#[no_mangle]
pub unsafe extern "C" fn jp_policy_info(policy: *const Policy, info_out: *mut PolicyInfo) -> i32 {
    guard("jp_policy_info", || {
        args::out("info_out", info_out)?;
        let info = POLICIES.with(policy, |p| Ok(PolicyInfo::from(&*p)))?;
        // SAFETY: checked non-NULL and aligned above.
        unsafe { info_out.write(info) };
        Ok(())
    })
}

/// Restarts the random stream `jp_policy_act` samples from: the same seed and calls give the
/// same actions. Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_HANDLE`. Thread-safe.
#[no_mangle]
pub extern "C" fn jp_policy_seed(policy: *mut Policy, seed: u64) -> i32 {
    guard("jp_policy_seed", || {
        POLICIES.with(policy, |p| {
            p.seed(seed);
            Ok(())
        })
    })
}

/// Sets the temperature `jp_policy_act` samples at (1 after loading: the policy as trained):
/// discrete heads draw from `softmax(logits / temperature)`, Gaussian actions take
/// `temperature` times the noise; `jp_policy_act_greedy` does not change. Errors:
/// `JP_ERR_NULL_POINTER`, `JP_ERR_INVALID_HANDLE`, `JP_ERR_INVALID_ARGUMENT` (outside
/// [1e-4, 1e4], where sampling is computed exactly; the temperature stays as it was).
/// Thread-safe.
#[no_mangle]
pub extern "C" fn jp_policy_set_temperature(policy: *mut Policy, temperature: f32) -> i32 {
    guard("jp_policy_set_temperature", || {
        POLICIES.with(policy, |p| Ok(p.set_temperature(temperature)?))
    })
}

/// The body shared by `jp_policy_act` and `jp_policy_act_greedy`.
///
/// # Safety
/// Every non-NULL pointer must point to as many elements as its length says.
#[allow(clippy::too_many_arguments)]
unsafe fn act(
    function: &str,
    policy: *const Policy,
    rows: usize,
    (obs, obs_len): (*const f32, usize),
    (masks, masks_len): (*const u8, usize),
    (actions, actions_len): (*mut f32, usize),
    sampled: bool,
) -> i32 {
    guard(function, || {
        args::nonzero("rows", rows)?;
        // SAFETY: the caller promises arrays of these lengths.
        let obs = unsafe { args::slice("obs", obs, obs_len) }?;
        let masks = unsafe { args::flags("masks", masks, masks_len) }?;
        POLICIES.with(policy, |p| {
            let info = PolicyInfo::from(&*p);
            args::rows_len("obs", obs.len(), rows, info.obs_dim, "obs_dim")?;
            args::rows_len("masks", masks.len(), rows, info.mask_len, "mask_len")?;
            args::rows_len("actions", actions_len, rows, info.n_sub, "n_sub")?;
            args::check_array("actions", actions.cast_const(), actions_len)?;
            args::disjoint(
                "actions",
                actions,
                actions_len,
                &[("obs", args::span(obs)), ("masks", args::span(masks))],
            )?;
            let chosen = if sampled {
                p.act(obs, masks)?
            } else {
                p.act_greedy(obs, masks)?
            };
            // SAFETY: checked above; the caller promises `actions_len` writable floats.
            unsafe { args::slice_mut("actions", actions, actions_len) }?.copy_from_slice(&chosen);
            Ok(())
        })
    })
}

/// Samples actions for `rows` raw observations (normalised inside as the training agent did):
/// Gaussian mean plus its standard deviation times noise, or each discrete head's choice drawn
/// from its legal entries (the autoregressive layout: the entity head's mask, then each
/// entity's masks of the later heads, as for `jp_agent_act`).
///
/// - `obs`: `rows * obs_dim` floats, row-major, finite.
/// - `masks`: `rows * mask_len` bytes, 1 = legal, 0 = masked out (NULL and 0 for continuous
///   actions).
/// - `actions`: receives `rows * n_sub` floats (discrete choices as whole numbers, 0 for a head
///   that takes no part: one not chosen by the heads it depends on, or whose mask leaves it no
///   legal choice, as in `jp_agent_act`); it must not overlap `obs` or `masks`. A masked-out
///   choice is never returned.
///
/// Errors: `JP_ERR_NULL_POINTER`, `JP_ERR_ZERO_SIZE` (`rows` is 0), `JP_ERR_SIZE_OVERFLOW`,
/// `JP_ERR_INVALID_HANDLE`, `JP_ERR_INVALID_ARGUMENT` (a length that does not fit the policy,
/// a mask byte other than 0 or 1), `JP_ERR_NON_FINITE` (NaN or an infinity in `obs`, or in the
/// actions or logits the policy computes from them). Nothing is written on failure.
/// Thread-safe; calls on one policy are serialised.
///
/// # Safety
/// Each non-NULL pointer must point to as many elements as its length says.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn jp_policy_act(
    policy: *mut Policy,
    rows: usize,
    obs: *const f32,
    obs_len: usize,
    masks: *const u8,
    masks_len: usize,
    actions: *mut f32,
    actions_len: usize,
) -> i32 {
    // SAFETY: forwarded from the caller.
    unsafe {
        act(
            "jp_policy_act",
            policy,
            rows,
            (obs, obs_len),
            (masks, masks_len),
            (actions, actions_len),
            true,
        )
    }
}

/// Greedy actions (Gaussian means, each head's most likely legal choice) for `rows` raw
/// observations; arguments, errors and thread safety as for `jp_policy_act`. It draws no
/// random numbers.
///
/// # Safety
/// As for `jp_policy_act`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn jp_policy_act_greedy(
    policy: *const Policy,
    rows: usize,
    obs: *const f32,
    obs_len: usize,
    masks: *const u8,
    masks_len: usize,
    actions: *mut f32,
    actions_len: usize,
) -> i32 {
    // SAFETY: forwarded from the caller.
    unsafe {
        act(
            "jp_policy_act_greedy",
            policy,
            rows,
            (obs, obs_len),
            (masks, masks_len),
            (actions, actions_len),
            false,
        )
    }
}
