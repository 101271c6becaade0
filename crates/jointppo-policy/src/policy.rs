//! A trained policy for acting only: loaded from a policy file (what `jointppo export` writes)
//! or straight from a full checkpoint, it acts (sampled or greedy, masks applied) in plain
//! Rust for any number of rows, normalising observations as the agent that trained it did.
//!
//! A policy file is a safetensors container (see [`crate::container`]) with `format` =
//! [`FORMAT`] and one JSON metadata entry, [`META_KEY`]: [`PolicyMeta`] (its own format name
//! and version, `obs_dim`, the action space, the network config and the observation
//! normaliser's statistics). Its tensors are the actor's parameters under the checkpoint's
//! names (`actor.0.weight`, ..., or `actor_trunk.conv1.weight`, ..., `actor_head.weight`) and,
//! for continuous actions, `log_std`; no critic, optimiser or rollout.

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::cnn::{PlainCnn, TrunkSizes, Weights, CONV1, CONV2, FEATURES};
use crate::container::{self, Array, Checkpoint, NamedArray};
use crate::distributions::{
    categorical_sample_at, check_actions_finite, check_log_std, gaussian_sample,
};
use crate::error::{Error, Result};
use crate::gridnet::{gridnet_shapes, PlainGridnet};
use crate::memory;
use crate::network::NetworkConfig;
use crate::normalize::{normalised, validate_obs_norm, ObsNormalizer};
use crate::plain_mlp::{Layer, PlainMlp};
use crate::rng::Rng;
use crate::space::{ActionSpace, DiscreteSpace};

/// The container format of a policy file.
pub const FORMAT: &str = "jointppo-policy";
/// The metadata entry holding [`PolicyMeta`] as JSON.
pub const META_KEY: &str = "policy";
/// The version of [`PolicyMeta`] this build writes, and the only one it reads.
pub const VERSION: u32 = 1;
/// The seed a loaded policy's random stream starts from (see [`Policy::seed`]).
pub const DEFAULT_SEED: u64 = 0;
/// The sampling temperatures [`Policy::set_temperature`] takes: far enough from 0 and from
/// f32's range that the noise `t * std` of a bounded log-std (see
/// [`crate::distributions::LOG_STD_BOUND`]) stays finite and well inside f32.
pub const TEMPERATURES: std::ops::RangeInclusive<f32> = 1e-4..=1e4;

/// What a policy file says besides its tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyMeta {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// Length of one observation.
    pub obs_dim: usize,
    /// The action space the policy acts in.
    pub action: ActionSpace,
    /// The network architecture the parameters belong to.
    pub network: NetworkConfig,
    /// The statistics raw observations are normalised with (none: used as they are).
    pub obs_norm: Option<ObsNormalizer>,
}

impl PolicyMeta {
    /// The metadata of a policy of this build's version.
    pub fn new(
        obs_dim: usize,
        action: ActionSpace,
        network: NetworkConfig,
        obs_norm: Option<ObsNormalizer>,
    ) -> Self {
        PolicyMeta {
            format: FORMAT.into(),
            version: VERSION,
            obs_dim,
            action,
            network,
            obs_norm,
        }
    }

    /// Checks everything acting relies on; the reason names the field.
    fn validate(&self) -> std::result::Result<(), String> {
        if self.obs_dim == 0 {
            return Err("obs_dim is 0".into());
        }
        self.action.validate("action").map_err(|e| e.to_string())?;
        if let ActionSpace::Discrete(d) = &self.action {
            // Sizes a hostile file could make overflow (the tensors' shapes bound the rest).
            let n_logits = d.heads.iter().try_fold(0usize, |a, &h| a.checked_add(h));
            let mask_len = n_logits.and_then(|n| d.heads[0].checked_mul(1 + n - d.heads[0]));
            if n_logits.is_none() || mask_len.is_none() {
                return Err("action.heads are too large".into());
            }
        }
        self.network
            .validate("network", self.obs_dim)
            .and_then(|()| self.network.validate_action("network", &self.action))
            .map_err(|e| e.to_string())?;
        if let Some(norm) = &self.obs_norm {
            norm.validate("obs_norm", self.obs_dim)?;
        }
        Ok(())
    }

    /// The tensors acting needs, with their shapes, in the order they are stored.
    pub fn tensors(&self) -> Vec<(String, Vec<usize>)> {
        let n_out = self.action.n_outputs();
        let mut out = Vec::new();
        let mut linear = |name: &str, inputs: usize, outputs: usize| {
            out.push((format!("{name}.weight"), vec![outputs, inputs]));
            out.push((format!("{name}.bias"), vec![outputs]));
        };
        match &self.network {
            NetworkConfig::Mlp { hidden, .. } => {
                let widths: Vec<usize> = std::iter::once(self.obs_dim)
                    .chain(hidden.iter().copied())
                    .chain(std::iter::once(n_out))
                    .collect();
                for (i, w) in widths.windows(2).enumerate() {
                    linear(&format!("actor.{i}"), w[0], w[1]);
                }
            }
            NetworkConfig::Cnn { obs_shape, .. } => {
                let s = TrunkSizes::new(*obs_shape);
                linear("actor_trunk.fc", s.flat(), FEATURES);
                linear("actor_head", FEATURES, n_out);
                out.splice(
                    0..0,
                    [
                        (
                            "actor_trunk.conv1.weight".into(),
                            vec![CONV1, s.channels, 3, 3],
                        ),
                        ("actor_trunk.conv1.bias".into(), vec![CONV1]),
                        ("actor_trunk.conv2.weight".into(), vec![CONV2, CONV1, 2, 2]),
                        ("actor_trunk.conv2.bias".into(), vec![CONV2]),
                    ],
                );
            }
            NetworkConfig::Gridnet {
                obs_shape,
                channels,
                ..
            } => {
                let per_cell = n_out / (obs_shape[1] * obs_shape[2]);
                let (encoder, decoder) = gridnet_shapes(obs_shape[0], channels, per_cell);
                for (i, (inputs, outputs)) in encoder.into_iter().enumerate() {
                    out.push((format!("encoder.{i}.weight"), vec![outputs, inputs, 3, 3]));
                    out.push((format!("encoder.{i}.bias"), vec![outputs]));
                }
                for (i, (inputs, outputs)) in decoder.into_iter().enumerate() {
                    out.push((format!("decoder.{i}.weight"), vec![inputs, outputs, 3, 3]));
                    out.push((format!("decoder.{i}.bias"), vec![outputs]));
                }
            }
        }
        if matches!(self.action, ActionSpace::Continuous { .. }) {
            out.push(("log_std".into(), vec![n_out]));
        }
        out
    }
}

/// The actor's forward pass.
#[derive(Clone, Debug)]
enum Actor {
    Mlp(PlainMlp),
    Cnn(PlainCnn),
    Gridnet(PlainGridnet),
}

/// A trained policy, for acting. See the module documentation.
#[derive(Clone, Debug)]
pub struct Policy {
    meta: PolicyMeta,
    /// The tensors of [`PolicyMeta::tensors`], in that order (kept for [`Policy::save`]).
    arrays: Vec<NamedArray>,
    actor: Actor,
    log_std: Vec<f32>,
    rng: Rng,
    /// What sampled actions divide the logits by (discrete) or scale the noise by (continuous):
    /// 1 samples the policy as trained; below 1 sharpens it towards the greedy action.
    temperature: f32,
}

fn bad(path: &Path, reason: impl Into<String>) -> Error {
    Error::PolicyFile {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl Policy {
    /// A policy of `meta` whose tensors `tensor(name, shape)` gives (it checks the shape and
    /// that the values are finite); `origin` names the source in errors.
    pub fn from_tensors(
        meta: PolicyMeta,
        origin: &Path,
        mut tensor: impl FnMut(&str, &[usize]) -> Result<Vec<f32>>,
    ) -> Result<Policy> {
        meta.validate().map_err(|r| bad(origin, r))?;
        let arrays = meta
            .tensors()
            .into_iter()
            .map(|(name, shape)| {
                let data = tensor(&name, &shape)?;
                Ok((name, shape, data))
            })
            .collect::<Result<Vec<NamedArray>>>()?;
        let mut by_name: HashMap<&str, &Vec<f32>> =
            arrays.iter().map(|(n, _, d)| (n.as_str(), d)).collect();
        let mut take = |name: &str| by_name.remove(name).cloned().unwrap_or_default();
        let actor = match &meta.network {
            NetworkConfig::Mlp { hidden, activation } => {
                let mut params = Vec::new();
                let mut layers = Vec::new();
                for (i, (_, shape, _)) in arrays
                    .chunks(2)
                    .take(hidden.len() + 1)
                    .map(|c| &c[0])
                    .enumerate()
                {
                    let weight = params.len();
                    params.extend(take(&format!("actor.{i}.weight")));
                    let bias = params.len();
                    params.extend(take(&format!("actor.{i}.bias")));
                    layers.push(Layer {
                        weight,
                        bias,
                        inputs: shape[1],
                        outputs: shape[0],
                    });
                }
                Actor::Mlp(PlainMlp::new(layers, Vec::new(), *activation, params))
            }
            NetworkConfig::Cnn { obs_shape, .. } => {
                let mut pair = |name: &str| {
                    (
                        take(&format!("{name}.weight")),
                        take(&format!("{name}.bias")),
                    )
                };
                Actor::Cnn(PlainCnn::new(
                    *obs_shape,
                    pair("actor_trunk.conv1"),
                    pair("actor_trunk.conv2"),
                    pair("actor_trunk.fc"),
                    pair("actor_head"),
                ))
            }
            NetworkConfig::Gridnet {
                obs_shape,
                channels,
                padded,
            } => {
                let mut blocks = |part: &str| -> Vec<Weights> {
                    (0..channels.len())
                        .map(|i| {
                            (
                                take(&format!("{part}.{i}.weight")),
                                take(&format!("{part}.{i}.bias")),
                            )
                        })
                        .collect()
                };
                let encoder = blocks("encoder");
                let gridnet = PlainGridnet::new(*obs_shape, encoder, blocks("decoder"));
                Actor::Gridnet(gridnet.padded(*padded))
            }
        };
        let log_std = take("log_std");
        check_log_std(&log_std).map_err(|r| bad(origin, r))?;
        Ok(Policy {
            meta,
            arrays,
            actor,
            log_std,
            rng: Rng::new(DEFAULT_SEED),
            temperature: 1.0,
        })
    }

    /// Loads a policy file, or the acting part of a full jointppo checkpoint (format version 2
    /// or 1: the config's spaces and network, the actor's weights, the observation statistics;
    /// the critic, the optimiser and the rollout are ignored).
    pub fn load(path: &Path) -> Result<Policy> {
        let bytes = container::read_bytes(path)?;
        Self::from_bytes(&bytes, path)
    }

    /// [`Policy::load`] from the bytes of a file; `origin` names it in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Policy> {
        let format = container::format_of(bytes, origin)?;
        let (ckpt, meta) = match format.as_deref() {
            Some(FORMAT) => {
                let ckpt = container::from_bytes(bytes, FORMAT, origin)?;
                let meta = policy_meta(&ckpt)?;
                (ckpt, meta)
            }
            Some(container::FORMAT) => {
                let ckpt = container::from_bytes(bytes, container::FORMAT, origin)?;
                let meta = checkpoint_meta(&ckpt)?;
                (ckpt, meta)
            }
            Some(other) => {
                return Err(bad(
                    origin,
                    format!("holds a `{other}`, neither a `{FORMAT}` nor a `{}`", container::FORMAT),
                ))
            }
            None => {
                return Err(bad(
                    origin,
                    "a safetensors file, but neither a jointppo policy file nor a checkpoint (no `format` metadata)",
                ))
            }
        };
        Self::from_tensors(meta, origin, |name, shape| {
            ckpt.f32_array(name, shape)
                .map_err(|e| bad(origin, without_prefix(e)))
        })
    }

    /// The policy file's bytes; `origin` names the destination in errors.
    pub fn to_bytes(&self, origin: &Path) -> Result<Vec<u8>> {
        let json = serde_json::to_string(&self.meta)
            .map_err(|e| bad(origin, format!("cannot serialise the policy: {e}")))?;
        let metadata = HashMap::from([(META_KEY.to_string(), json)]);
        let arrays: Vec<(String, Array)> = container::f32_arrays(&self.arrays);
        container::to_bytes(origin, FORMAT, arrays, metadata)
    }

    /// Writes the policy file to `path`, whole or not at all (as checkpoints are written).
    pub fn save(&self, path: &Path) -> Result<()> {
        container::replace_file(path, &self.to_bytes(path)?)
    }

    /// The file's metadata.
    pub fn meta(&self) -> &PolicyMeta {
        &self.meta
    }

    /// Length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.meta.obs_dim
    }

    /// The action space the policy acts in.
    pub fn action_space(&self) -> &ActionSpace {
        &self.meta.action
    }

    /// Mask entries per row (0 for continuous actions).
    pub fn mask_len(&self) -> usize {
        self.meta.action.mask_len()
    }

    /// Action entries per row: sub-actions (dimensions or heads).
    pub fn n_sub(&self) -> usize {
        self.meta.action.n_sub()
    }

    /// Restarts the random stream sampled actions draw from ([`DEFAULT_SEED`] after loading).
    pub fn seed(&mut self, seed: u64) {
        self.rng = Rng::new(seed);
    }

    /// Sets the sampling temperature of [`Policy::act`] (1 after loading: the policy as trained).
    /// Discrete heads sample from `softmax(logits / t)`, Gaussian actions from
    /// `mean + t * std * noise`; greedy actions do not change. `t` must lie in
    /// [`TEMPERATURES`], where both are computed exactly and stay finite.
    pub fn set_temperature(&mut self, t: f32) -> Result<()> {
        if !TEMPERATURES.contains(&t) {
            return Err(Error::arg(
                "temperature",
                format!(
                    "must be between {} and {} (1 samples the policy as trained), got {t:e}",
                    TEMPERATURES.start(),
                    TEMPERATURES.end()
                ),
            ));
        }
        self.temperature = t;
        Ok(())
    }

    /// The sampling temperature (see [`Policy::set_temperature`]).
    pub fn temperature(&self) -> f32 {
        self.temperature
    }

    /// Actor outputs (Gaussian means or concatenated logits, `[rows, n_outputs]`) for raw
    /// observations `[rows, obs_dim]` (normalised here as the agent does).
    pub fn actor_outputs(&self, obs: &[f32]) -> Result<Vec<f32>> {
        self.meta
            .action
            .rows_of(self.meta.obs_dim, obs, &[], false)?;
        Ok(self.forward(obs))
    }

    fn forward(&self, raw: &[f32]) -> Vec<f32> {
        let obs = normalised(self.meta.obs_norm.as_ref(), raw);
        match &self.actor {
            // One row at a time below the size where a product over all rows pays off.
            Actor::Mlp(mlp) if mlp.worth_it(obs.len() / self.meta.obs_dim) => {
                mlp.actor_outputs(&obs)
            }
            Actor::Mlp(mlp) => mlp.actor_outputs_batched(&obs),
            Actor::Cnn(cnn) => cnn.actor_outputs(&obs),
            Actor::Gridnet(gridnet) => gridnet.actor_outputs(&obs),
        }
    }

    /// The same policy for a map of `height x width` cells (a gridnet's weights do not depend
    /// on the map size): observations of that map's size, its cells as the entities. Refused
    /// for other networks, and where observations are normalised (their statistics are per
    /// cell of the map trained on).
    pub fn for_map(&self, height: usize, width: usize) -> Result<Policy> {
        let NetworkConfig::Gridnet {
            obs_shape: [planes, ..],
            channels,
            padded,
        } = &self.meta.network
        else {
            return Err(Error::arg(
                "map size",
                "only a gridnet policy (network.kind = \"gridnet\") plays other map sizes; this one's weights are for its own",
            ));
        };
        if self.meta.obs_norm.is_some() {
            return Err(Error::arg(
                "map size",
                "this policy normalises observations with per-cell statistics of the map it was trained on",
            ));
        }
        let ActionSpace::Discrete(space) = &self.meta.action else {
            unreachable!("a gridnet's action space is discrete (checked on load)")
        };
        let per_cell = PerCell {
            planes: *planes,
            outputs: self.meta.action.n_outputs() / space.heads[0],
            mask: self.meta.action.mask_len() / space.heads[0],
        };
        let needed = per_cell.bytes_to_act(channels) * height as f64 * width as f64;
        let limit = memory::default_limit(memory::physical_memory());
        if needed > limit {
            return Err(Error::arg(
                "map size",
                format!(
                    "{height}x{width} is too large: acting on one observation of it takes about {} \
                     of memory, more than half of this machine's ({})",
                    memory::human(needed),
                    memory::human(limit)
                ),
            ));
        }
        let cells = height
            .checked_mul(width)
            .filter(|&c| c > 0)
            .ok_or_else(|| Error::arg("map size", format!("{height}x{width} has no cells")))?;
        let obs_shape = [*planes, height, width];
        let mut meta = self.meta.clone();
        meta.obs_dim = planes * cells;
        meta.network = NetworkConfig::Gridnet {
            obs_shape,
            channels: channels.clone(),
            padded: *padded,
        };
        let mut heads = space.heads.clone();
        heads[0] = cells;
        meta.action = ActionSpace::Discrete(DiscreteSpace {
            heads,
            ..space.clone()
        });
        meta.validate().map_err(|r| Error::arg("map size", r))?;
        let Actor::Gridnet(gridnet) = &self.actor else {
            unreachable!("a gridnet config has a gridnet actor")
        };
        Ok(Policy {
            meta,
            arrays: self.arrays.clone(),
            actor: Actor::Gridnet(gridnet.for_shape(obs_shape)),
            log_std: self.log_std.clone(),
            rng: self.rng.clone(),
            temperature: self.temperature,
        })
    }

    /// Sampled actions `[rows, n_sub]` (discrete choices as whole numbers, 0 for a head that
    /// takes no part) for raw observations `[rows, obs_dim]` under `masks` `[rows, mask_len]`
    /// (empty for continuous actions), at the temperature set (see [`Policy::set_temperature`]):
    /// Gaussian `mean + std * noise`, or each head's choice drawn from its legal entries.
    pub fn act(&mut self, obs: &[f32], masks: &[bool]) -> Result<Vec<f32>> {
        let mut rng = self.rng.clone();
        let actions = self.act_with(obs, masks, Some(&mut rng))?;
        self.rng = rng;
        Ok(actions)
    }

    /// Greedy actions (Gaussian means, each head's most likely legal choice); as [`Policy::act`].
    pub fn act_greedy(&self, obs: &[f32], masks: &[bool]) -> Result<Vec<f32>> {
        self.act_with(obs, masks, None)
    }

    /// Discrete actions `[rows, n_sub]` for `rows` mask rows that all see the one observation
    /// `obs` (`[1, obs_dim]`): one forward pass, then each row drawn under its own mask, as
    /// [`Policy::act`] (sampled) or [`Policy::act_greedy`] (`greedy`) would draw it from that
    /// observation. For a bot out of time in a game cycle: its remaining units choose from one
    /// pass instead of one pass each.
    pub fn act_each_mask(&mut self, obs: &[f32], masks: &[bool], greedy: bool) -> Result<Vec<f32>> {
        let ActionSpace::Discrete(space) = &self.meta.action else {
            return Err(Error::arg(
                "masks",
                "act_each_mask is for discrete actions (continuous actions have no masks)",
            ));
        };
        let m = space.mask_len();
        if masks.is_empty() || masks.len() % m != 0 {
            return Err(Error::arg(
                "masks",
                format!(
                    "has {} entries, not a whole number of rows of {m}",
                    masks.len()
                ),
            ));
        }
        if obs.len() != self.meta.obs_dim {
            return Err(Error::arg(
                "obs",
                format!(
                    "has {} values; act_each_mask takes one observation of obs_dim {}",
                    obs.len(),
                    self.meta.obs_dim
                ),
            ));
        }
        crate::error::check_finite("obs", obs)?;
        let out = self.forward(obs);
        let mut rng = self.rng.clone();
        let mut actions = Vec::with_capacity(masks.len() / m * space.heads.len());
        for row in masks.chunks_exact(m) {
            let draw = (!greedy).then_some(&mut rng);
            let sample = categorical_sample_at(space, &out, row, draw, self.temperature)?;
            actions.extend(sample.actions.iter().map(|&a| a as f32));
        }
        if !greedy {
            self.rng = rng;
        }
        Ok(actions)
    }

    fn act_with(&self, obs: &[f32], masks: &[bool], rng: Option<&mut Rng>) -> Result<Vec<f32>> {
        self.meta
            .action
            .rows_of(self.meta.obs_dim, obs, masks, true)?;
        let out = self.forward(obs);
        match &self.meta.action {
            ActionSpace::Continuous { .. } => {
                let actions = match rng {
                    Some(rng) => {
                        // ln 1 = 0: at temperature 1 the standard deviations are exactly the
                        // policy's.
                        let ln_t = self.temperature.ln();
                        let log_std: Vec<f32> = self.log_std.iter().map(|l| l + ln_t).collect();
                        gaussian_sample(&out, &log_std, rng)
                    }
                    None => out,
                };
                check_actions_finite(&actions)?;
                Ok(actions)
            }
            ActionSpace::Discrete(space) => {
                let sample = categorical_sample_at(space, &out, masks, rng, self.temperature)?;
                Ok(sample.actions.iter().map(|&a| a as f32).collect())
            }
        }
    }
}

/// What each cell of a gridnet's map holds: observation planes, actor outputs, mask entries.
struct PerCell {
    planes: usize,
    outputs: usize,
    mask: usize,
}

impl PerCell {
    /// Bytes acting on one observation takes per cell of the map, an estimate in f64 (so that
    /// no map size overflows it): the observation, each block's input patches and output
    /// (the encoder's at a quarter of the cells of the one before, the decoder's mirrored), the
    /// outputs and the mask.
    fn bytes_to_act(&self, channels: &[usize]) -> f64 {
        let blocks: f64 = channels
            .iter()
            .enumerate()
            .map(|(i, &c)| 2.0 * 10.0 * c as f64 / 4f64.powi(i as i32))
            .sum();
        4.0 * (10.0 * self.planes as f64 + blocks + self.outputs as f64) + self.mask as f64
    }
}

/// An error's reason without the `checkpoint PATH:` its display starts with.
fn without_prefix(e: Error) -> String {
    match e {
        Error::Checkpoint { reason, .. } | Error::PolicyFile { reason, .. } => reason,
        e => e.to_string(),
    }
}

/// The [`PolicyMeta`] of a policy file.
fn policy_meta(ckpt: &Checkpoint) -> Result<PolicyMeta> {
    let value: serde_json::Value = ckpt.meta_json(META_KEY)?;
    let version = value.get("version").and_then(serde_json::Value::as_u64);
    if value.get("format").and_then(serde_json::Value::as_str) != Some(FORMAT) {
        return Err(bad(
            &ckpt.path,
            format!("metadata `{META_KEY}` does not name the format `{FORMAT}`"),
        ));
    }
    if version != Some(VERSION as u64) {
        return Err(bad(
            &ckpt.path,
            format!(
                "policy format version {}; this build reads version {VERSION}",
                version.map_or_else(|| "none".to_string(), |v| v.to_string())
            ),
        ));
    }
    serde_json::from_value(value).map_err(|e| {
        bad(
            &ckpt.path,
            format!("metadata `{META_KEY}` is unreadable: {e}"),
        )
    })
}

/// What acting needs from a full checkpoint's `config` and `state` entries.
fn checkpoint_meta(ckpt: &Checkpoint) -> Result<PolicyMeta> {
    #[derive(Deserialize)]
    struct Config {
        obs_dim: Option<usize>,
        action: Option<ActionSpace>,
        #[serde(default)]
        network: NetworkConfig,
        env: Option<serde_json::Value>,
        #[serde(default)]
        ppo: Ppo,
    }
    /// The config's `ppo.norm_obs`, with the core's default (true) where it is not written.
    #[derive(Deserialize)]
    struct Ppo {
        #[serde(default = "yes")]
        norm_obs: bool,
    }
    impl Default for Ppo {
        fn default() -> Self {
            Ppo { norm_obs: true }
        }
    }
    fn yes() -> bool {
        true
    }
    #[derive(Deserialize)]
    struct State {
        obs_norm: Option<ObsNormalizer>,
    }
    let cfg: Config = ckpt.meta_json("config")?;
    let state: State = ckpt.meta_json("state")?;
    let (Some(obs_dim), Some(action)) = (cfg.obs_dim, cfg.action) else {
        let env = cfg
            .env
            .as_ref()
            .and_then(|e| e.get("id"))
            .and_then(serde_json::Value::as_str)
            .map_or_else(String::new, |id| format!(" (env `{id}` gives them)"));
        return Err(bad(
            &ckpt.path,
            format!("its config has no obs_dim or action{env}; write a policy file from it with `jointppo export`"),
        ));
    };
    validate_obs_norm(
        state.obs_norm.as_ref(),
        cfg.ppo.norm_obs,
        "state.obs_norm",
        obs_dim,
    )
    .map_err(|r| bad(&ckpt.path, r))?;
    Ok(PolicyMeta::new(
        obs_dim,
        action,
        cfg.network,
        state.obs_norm,
    ))
}
