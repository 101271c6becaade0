//! Asynchronous training in one process: sampler threads and the trainer around a
//! [`MemoryStore`] (what `jointppo train --async` runs).

use std::sync::Arc;
use std::time::Duration;

use super::memory::MemoryStore;
use super::sampler::{EnvBatch, Sampler};
use super::store::ExperienceStore;
use super::trainer::{AsyncUpdate, Trainer};
use crate::agent::Agent;
use crate::config::Config;
use crate::error::Result;
use jointppo_policy::rng::Rng;

/// Trains `cfg` with `cfg.asynchronous.samplers` sampler threads, sampler `i` stepping the
/// environments `make_envs(i)`; `on_update` sees every update. Returns the trainer at the end
/// (its agent is the trained one; its accounting says where every segment went).
pub fn train_in_process(
    cfg: Config,
    make_envs: &(dyn Fn(usize) -> Result<Box<dyn EnvBatch>> + Sync),
    on_update: &mut dyn FnMut(&Trainer, &AsyncUpdate) -> Result<()>,
) -> Result<Trainer> {
    let a = &cfg.asynchronous;
    let capacity = if a.queue_capacity == 0 {
        2 * a.samplers
    } else {
        a.queue_capacity
    };
    let memory = Arc::new(MemoryStore::new(capacity));
    let store: Arc<dyn ExperienceStore> = memory.clone();
    let mut trainer = Trainer::new(Agent::new(cfg.clone())?, store.clone(), None)?;
    let mut seeds = Rng::new(cfg.seed ^ 0xA5A5_5A5A);
    let sampler_seeds: Vec<u64> = (0..a.samplers)
        .map(|i| seeds.fork(i as u64).next_u64())
        .collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = sampler_seeds
            .iter()
            .enumerate()
            .map(|(i, &seed)| {
                let (cfg, store) = (cfg.clone(), store.clone());
                scope.spawn(move || {
                    let result = make_envs(i)
                        .and_then(|envs| Sampler::new(format!("sampler-{i}"), cfg, envs, seed))
                        .and_then(|mut s| s.run(store.as_ref(), Duration::from_secs(60)));
                    if result.is_err() {
                        // Wake the trainer rather than let it wait for experience that won't come.
                        let _ = store.request_stop();
                    }
                    result
                })
            })
            .collect();
        let mut trained = (|| {
            while !trainer.finished() {
                trainer.step(on_update)?;
            }
            Ok(())
        })();
        let _ = store.request_stop();
        for handle in handles {
            let joined = handle.join().unwrap_or_else(|_| {
                Err(crate::error::Error::State(
                    "a sampler thread panicked".into(),
                ))
            });
            // A sampler's own error explains a trainer error that followed it.
            if let Err(e) = joined {
                trained = Err(e);
            }
        }
        trained?;
        // What is left when the run ends is counted (`run_ended`); its notes go unreported,
        // `on_update` sees updates only.
        trainer.finish(Duration::from_secs(1)).map(drop)
    })?;
    Ok(trainer)
}
