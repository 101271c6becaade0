//! A sampler: acts in its environments with its copy of the published parameters, cuts the
//! experience into segments and pushes them; picks up newer parameters between segments.

use std::thread::sleep;
use std::time::{Duration, Instant};

use super::params;
use super::store::ExperienceStore;
use crate::config::Config;
use crate::episodes::EpisodeTracker;
use crate::error::{Error, Result};
use crate::experience::segment::Segment;
use crate::torch::TorchPolicy;
use jointppo_policy::normalize::{normalised, ObsNormalizer};
use jointppo_policy::rng::Rng;

pub use crate::envs::EnvBatch;

/// How long a heartbeat keeps a sampler counted as alive.
const ALIVE_FOR: Duration = Duration::from_secs(15);

/// Why parameters were not loaded.
enum Refresh {
    /// The sampler cannot work with this trainer or store.
    Fatal(Error),
    /// These parameters cannot be used; the trainer republishes good ones.
    Unusable(Error),
}

/// A sampler: its environments, its policy copy and the store it pushes to.
pub struct Sampler {
    id: String,
    cfg: Config,
    fingerprint: String,
    policy: TorchPolicy,
    obs_norm: Option<ObsNormalizer>,
    version: Option<u64>,
    envs: Box<dyn EnvBatch>,
    obs: Vec<f32>,
    rng: Rng,
    seq: u64,
    incarnation: u64,
    /// The run of the parameters it acts with.
    run: String,
    /// The running episode of each environment.
    episodes: EpisodeTracker,
    /// When the previous segment was handed to the store (for the effective sampling rate,
    /// waiting on a full store included).
    previous_push: Option<Instant>,
}

impl Sampler {
    /// A sampler named `id` (unique among the samplers of a run) over `envs`.
    pub fn new(id: String, cfg: Config, mut envs: Box<dyn EnvBatch>, seed: u64) -> Result<Self> {
        cfg.validate()?;
        let (obs_dim, action) = cfg.spaces()?;
        if envs.len() != cfg.num_envs {
            return Err(Error::arg(
                "envs",
                format!(
                    "{} environments, the config says num_envs = {}",
                    envs.len(),
                    cfg.num_envs
                ),
            ));
        }
        let fingerprint = super::fingerprint(&cfg)?;
        let policy = TorchPolicy::new(obs_dim, action, &cfg.network, cfg.seed);
        let obs = envs.reset();
        Ok(Sampler {
            episodes: EpisodeTracker::new(cfg.num_envs),
            id,
            cfg,
            fingerprint,
            policy,
            obs_norm: None,
            version: None,
            envs,
            obs,
            rng: Rng::new(seed),
            seq: 0,
            incarnation: jointppo_policy::rng::random_u64(),
            run: String::new(),
            previous_push: None,
        })
    }

    /// The version of the parameters it acts with (None before the first arrived).
    pub fn version(&self) -> Option<u64> {
        self.version
    }

    /// Loads the store's parameters if they are not the ones it acts with. A trainer of another
    /// config is refused (`Fatal`); parameters that cannot be used (corrupted, unsigned or
    /// wrongly signed where the store has a key) are `Unusable`: the sampler waits for the
    /// trainer to republish them.
    fn refresh(&mut self, store: &dyn ExperienceStore) -> std::result::Result<bool, Refresh> {
        let held = self.version.map(|version| (self.run.as_str(), version));
        let latest = store.latest(held).map_err(|e| match e {
            Error::Store { .. } => Refresh::Fatal(e),
            other => Refresh::Unusable(other),
        })?;
        let Some((version, bytes)) = latest else {
            return Ok(false);
        };
        let published = params::decode(&bytes, &format!("parameters version {version}"))
            .map_err(Refresh::Unusable)?;
        if published.fingerprint != self.fingerprint {
            return Err(Refresh::Fatal(Error::State(format!(
                "the trainer publishes parameters for another config or wire format (fingerprint {}, this sampler's {}): obs_dim, action, network, num_envs, async.segment_len and the wire format version must match",
                published.fingerprint, self.fingerprint
            ))));
        }
        self.policy
            .load_parameters(&published.tensors)
            .map_err(Refresh::Unusable)?;
        self.obs_norm = published.obs_norm;
        self.version = Some(published.version);
        self.run = published.run;
        Ok(true)
    }

    /// [`Sampler::refresh`], waiting (at most `wait`) while the parameters are unusable.
    fn refresh_waiting(&mut self, store: &dyn ExperienceStore, wait: Duration) -> Result<bool> {
        let deadline = Instant::now() + wait;
        loop {
            match self.refresh(store) {
                Ok(fresh) => return Ok(fresh),
                Err(Refresh::Fatal(e)) => return Err(e),
                Err(Refresh::Unusable(e)) => {
                    if store.stop_requested()? {
                        return Err(Error::State(format!(
                            "the run stopped while the published parameters were unusable: {e}"
                        )));
                    }
                    if Instant::now() > deadline {
                        return Err(Error::State(format!(
                            "the published parameters stayed unusable for {:.0} s: {e}",
                            wait.as_secs_f64()
                        )));
                    }
                    store.heartbeat(&self.id, ALIVE_FOR)?;
                    sleep(Duration::from_millis(200));
                }
            }
        }
    }

    /// Waits (at most `wait`) for the first parameters, then pushes segments until the store
    /// asks samplers to stop. Returns the number of segments pushed. Unusable parameters
    /// (corrupted, or unsigned where the store has a key) are waited out for at most `wait`.
    pub fn run(&mut self, store: &dyn ExperienceStore, wait: Duration) -> Result<u64> {
        let deadline = Instant::now() + wait;
        while self.version.is_none() && !self.refresh_waiting(store, wait)? {
            if store.stop_requested()? {
                return Ok(0);
            }
            if Instant::now() > deadline {
                return Err(Error::State(format!(
                    "no parameters were published within {:.0} s: is a trainer running on {}?",
                    wait.as_secs_f64(),
                    store.describe()
                )));
            }
            sleep(Duration::from_millis(50));
        }
        let mut pushed = 0;
        let capacity = self.cfg.asynchronous.capacity();
        while !store.stop_requested()? {
            store.heartbeat(&self.id, ALIVE_FOR)?;
            // Wait for the trainer rather than run arbitrarily far ahead of it; then act with
            // the freshest parameters.
            while store.backlog()? >= capacity && !store.stop_requested()? {
                store.heartbeat(&self.id, ALIVE_FOR)?;
                sleep(Duration::from_millis(20));
            }
            self.refresh_waiting(store, wait)?;
            let segment = self.collect()?;
            store.push(&segment)?;
            self.previous_push = Some(Instant::now());
            pushed += 1;
        }
        store.leave(&self.id)?;
        Ok(pushed)
    }

    /// Acts for `segment_len` steps in every environment.
    pub fn collect(&mut self) -> Result<Segment> {
        let started = self.previous_push.unwrap_or_else(Instant::now);
        let (n, steps) = (self.cfg.num_envs, self.cfg.asynchronous.segment_len);
        let mut s = Segment {
            sampler: self.id.clone(),
            incarnation: self.incarnation,
            seq: self.seq,
            run: self.run.clone(),
            version: self.version.unwrap_or(0),
            fingerprint: self.fingerprint.clone(),
            n_envs: n,
            steps,
            ..Default::default()
        };
        for _ in 0..steps {
            let obs = normalised(self.obs_norm.as_ref(), &self.obs);
            let masks = self.envs.masks();
            let out = self.policy.act(&obs, &masks, Some(&mut self.rng))?;
            let step = self.envs.step(&out.actions)?;
            let d = self.obs.len() / n;
            for e in (0..n).filter(|&e| step.truncated[e]) {
                s.final_obs
                    .extend_from_slice(&step.final_obs[e * d..(e + 1) * d]);
            }
            for episode in self
                .episodes
                .step(&step.rewards, &step.terminated, &step.truncated)
            {
                s.episode_returns.push(episode.ret as f32);
                s.episode_lengths.push(episode.length as f32);
            }
            s.columns.push_action(&self.obs, &out);
            s.columns
                .push_outcome(&step.rewards, &step.terminated, &step.truncated);
            self.obs = step.obs;
        }
        s.next_obs = self.obs.clone();
        s.samples_per_s = (s.samples() as f64 / started.elapsed().as_secs_f64().max(1e-9)) as f32;
        self.seq += 1;
        Ok(s)
    }
}
