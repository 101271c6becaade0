//! Published parameters: a versioned snapshot of the trainer's policy and observation
//! statistics that samplers act with. The wire form is a safetensors blob (format
//! [`PARAMS_FORMAT`]) carrying the version and the config fingerprint, so a sampler can refuse a
//! trainer of another config.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::error::{Error, Result};
use crate::torch::TorchPolicy;
use jointppo_policy::container::{self, f32_arrays, Checkpoint};
use jointppo_policy::normalize::ObsNormalizer;

/// The container format of published parameters.
pub const PARAMS_FORMAT: &str = "jointppo-params";

/// Encodes `policy`'s parameters and the observation statistics as version `version`.
pub fn encode(
    policy: &TorchPolicy,
    obs_norm: Option<&ObsNormalizer>,
    version: u64,
    fingerprint: &str,
    run: &str,
) -> Result<Vec<u8>> {
    let owned = policy.parameter_arrays();
    let obs_norm = serde_json::to_string(&obs_norm)
        .map_err(|e| Error::State(format!("cannot encode the observation statistics: {e}")))?;
    let metadata = HashMap::from([
        ("version".to_string(), version.to_string()),
        ("fingerprint".to_string(), fingerprint.to_string()),
        ("run".to_string(), run.to_string()),
        ("obs_norm".to_string(), obs_norm),
    ]);
    Ok(container::to_bytes(
        Path::new("parameters"),
        PARAMS_FORMAT,
        f32_arrays(&owned),
        metadata,
    )?)
}

/// Parameters as a sampler receives them.
pub struct Published {
    /// Version of the parameters (one per trainer update).
    pub version: u64,
    /// Fingerprint of the trainer's config (see [`super::fingerprint`]).
    pub fingerprint: String,
    /// The trainer's run id.
    pub run: String,
    /// The observation statistics to normalise with (none without normalisation).
    pub obs_norm: Option<ObsNormalizer>,
    /// The policy's parameter tensors.
    pub tensors: Checkpoint,
}

/// Decodes the wire form; `origin` names the source in errors.
pub fn decode(bytes: &[u8], origin: &str) -> Result<Published> {
    let tensors = container::from_bytes(bytes, PARAMS_FORMAT, Path::new(origin))?;
    let version = tensors
        .meta("version")?
        .parse()
        .map_err(|_| Error::arg(format!("{origin}.version"), "is not a number"))?;
    Ok(Published {
        version,
        fingerprint: tensors.meta("fingerprint")?.to_string(),
        run: tensors.meta("run")?.to_string(),
        obs_norm: tensors.meta_json("obs_norm")?,
        tensors,
    })
}

/// The observation statistics of the versions published lately. A segment is normalised with
/// those its sampler acted with, as the serial learner trains on observations as its policy saw
/// them: with the trainer's newer statistics instead, the policy's inputs would move between
/// acting and training, and PPO's ratio would count that as a policy change (and clip it).
#[derive(Clone, Debug, Default)]
pub struct PublishedStats(BTreeMap<u64, ObsNormalizer>);

impl PublishedStats {
    /// Keeps `obs_norm` as version `version`'s, forgetting versions more than `max_lag` older.
    pub fn record(&mut self, version: u64, obs_norm: Option<&ObsNormalizer>, max_lag: u64) {
        if let Some(norm) = obs_norm {
            self.0.insert(version, norm.clone());
        }
        self.0.retain(|&v, _| v.saturating_add(max_lag) >= version);
    }

    /// The statistics version `version` was published with, if kept (not those of versions
    /// from before a trainer resumed).
    pub fn of(&self, version: u64) -> Option<&ObsNormalizer> {
        self.0.get(&version)
    }
}
