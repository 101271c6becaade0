//! Asynchronous PPO in one process: it learns, every segment is accounted for, policy lag is
//! bounded, foreign or malformed segments are dropped and counted, and nothing is trained twice.

use std::sync::Arc;
use std::time::Duration;

use jointppo::asynchronous::in_process::train_in_process;
use jointppo::asynchronous::memory::MemoryStore;
use jointppo::asynchronous::sampler::{EnvBatch, Sampler};
use jointppo::asynchronous::store::ExperienceStore;
use jointppo::asynchronous::trainer::Trainer;
use jointppo::envs::VecEnv;
use jointppo::evaluate::episode_returns;
use jointppo::{Agent, Config};

fn config(extra: &[&str]) -> Config {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/smoke.toml"
    ))
    .unwrap();
    let overrides: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    Config::from_toml_with_overrides(&text, &overrides).unwrap()
}

fn envs_of(cfg: &Config) -> impl Fn(usize) -> jointppo::Result<Box<dyn EnvBatch>> + Sync + '_ {
    move |i| {
        Ok(Box::new(VecEnv::from_config(
            cfg.env.as_ref().unwrap(),
            cfg.num_envs,
            100 + i as u64,
        )?) as Box<dyn EnvBatch>)
    }
}

#[test]
fn in_process_async_training_learns_and_accounts_for_every_segment() {
    let cfg = config(&[
        "total_timesteps=40960",
        "async.samplers=2",
        "async.segment_len=32",
        "async.max_policy_lag=2",
    ]);
    let mut lags = Vec::new();
    let trainer = train_in_process(cfg.clone(), &envs_of(&cfg), &mut |_, u| {
        lags.push((u.lag_min, u.lag_max));
        assert!(
            u.lag_max <= 2,
            "a segment beyond the lag bound was trained on"
        );
        Ok(())
    })
    .unwrap();
    let acc = trainer.accounting();
    assert_eq!(acc.received, acc.trained + acc.dropped_total());
    assert!(acc.trained >= 40960 / (8 * 32), "{acc:?}");
    assert!(!lags.is_empty());
    let acc = acc.clone();
    let mut agent = trainer.into_agent();
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), 8, 777).unwrap();
    let returns = episode_returns(&mut agent, &mut envs, 64, true).unwrap();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    eprintln!("async in-process: greedy return {mean:.2}, accounting {acc:?}");
    assert!(mean > 13.0, "greedy return {mean:.2}");
}

/// A trainer of a small run (`extra` overrides) on an in-process store, and a sampler holding
/// its parameters.
fn small_run(extra: &[&str]) -> (Config, Arc<dyn ExperienceStore>, Trainer, Sampler) {
    let mut overrides = vec!["total_timesteps=512", "async.segment_len=16", "num_envs=2"];
    overrides.extend(extra);
    let cfg = config(&overrides);
    let store: Arc<dyn ExperienceStore> = Arc::new(MemoryStore::new(64));
    let trainer = Trainer::new(Agent::new(cfg.clone()).unwrap(), store.clone(), None).unwrap();
    let mut sampler = Sampler::new(
        "s".into(),
        cfg.clone(),
        Box::new(VecEnv::from_config(cfg.env.as_ref().unwrap(), 2, 5).unwrap()),
        9,
    )
    .unwrap();
    // The sampler needs the published parameters before it can act.
    store.request_stop().unwrap();
    assert_eq!(
        sampler.run(store.as_ref(), Duration::from_secs(1)).unwrap(),
        0
    );
    store.clear_stop().unwrap();
    (cfg, store, trainer, sampler)
}

#[test]
fn foreign_and_malformed_segments_are_dropped_and_counted() {
    let (_, store, mut trainer, mut sampler) = small_run(&[]);
    let mut good = sampler.collect().unwrap();
    let mut foreign = good.clone();
    foreign.fingerprint = "0000000000000000".into();
    let mut malformed = good.clone();
    malformed.columns.logp.pop();
    let mut nan = good.clone();
    nan.columns.rewards[3] = f32::NAN;
    for s in [&foreign, &malformed, &nan] {
        store.push(s).unwrap();
    }
    // Enough good segments for the 512-step batch.
    for _ in 0..16 {
        good.seq += 1;
        store.push(&good).unwrap();
    }
    let update = trainer.step(&mut |_, _| Ok(())).unwrap();
    let acc = trainer.accounting();
    assert_eq!(acc.dropped.get("foreign"), Some(&1), "{acc:?}");
    assert_eq!(acc.dropped.get("malformed"), Some(&2), "{acc:?}");
    assert!(
        acc.trained >= 8,
        "a 256-step batch of 32-step segments: {acc:?}"
    );
    assert_eq!(acc.received, acc.trained + acc.dropped_total());
    assert_eq!(update.notes.len(), 3);
    assert!(
        update.notes.iter().any(|n| n.contains("segment.logp")),
        "{:?}",
        update.notes
    );
    assert!(
        update.notes.iter().any(|n| n.contains("segment.rewards")),
        "{:?}",
        update.notes
    );
    // What is left when the run ends is counted too.
    trainer.finish(Duration::from_millis(100)).unwrap();
    let acc = trainer.accounting();
    assert_eq!(store.produced().unwrap(), acc.received);
    assert_eq!(acc.received, acc.trained + acc.dropped_total());
    assert!(
        acc.dropped.get("run_ended").is_some_and(|&n| n > 0),
        "{acc:?}"
    );
}

#[test]
fn replays_future_versions_other_runs_and_occupied_stores_are_refused() {
    let (cfg, store, mut trainer, mut sampler) = small_run(&[]);
    // A second trainer on the same store would mix two runs: refused, unless told to clear it.
    let refused = Trainer::new(Agent::new(cfg.clone()).unwrap(), store.clone(), None);
    let err = refused
        .err()
        .expect("a store holding a run is refused")
        .to_string();
    assert!(
        err.contains("another run") && err.contains("--fresh"),
        "{err}"
    );
    let first = sampler.collect().unwrap();
    assert_eq!(first.run, trainer.run_id());
    let mut future = first.clone();
    future.seq = 100;
    future.version = 1;
    let mut other_run = first.clone();
    other_run.seq = 101;
    other_run.run = "0123456789abcdef".into();
    for s in [&first, &first, &future, &other_run, &first] {
        store.push(s).unwrap();
    }
    for _ in 0..16 {
        store.push(&sampler.collect().unwrap()).unwrap();
    }
    trainer.step(&mut |_, _| Ok(())).unwrap();
    let acc = trainer.accounting();
    assert_eq!(acc.dropped.get("duplicate"), Some(&2), "{acc:?}");
    assert_eq!(acc.dropped.get("from_the_future"), Some(&1), "{acc:?}");
    assert_eq!(acc.dropped.get("foreign"), Some(&1), "{acc:?}");
    assert_eq!(acc.received, acc.trained + acc.dropped_total());
}

/// A new run on the store (a trainer with `--fresh`) counts its versions from 0 again, so it
/// publishes the version a sampler of the old run may still hold: the sampler takes the new
/// run's parameters all the same (it once kept the old ones, and every segment it pushed was
/// dropped as foreign while the new trainer waited for experience).
#[test]
fn a_sampler_follows_a_new_run_that_publishes_the_version_it_holds() {
    let (cfg, store, old, sampler) = small_run(&[]);
    assert_eq!(sampler.version(), Some(0));
    let old_run = old.run_id().to_string();
    drop(old);
    let new = Trainer::fresh(
        Agent::new(cfg).unwrap(),
        store.clone(),
        None,
        true,
        "new-run".into(),
    )
    .unwrap();
    assert_ne!(new.run_id(), old_run);
    let pushing = {
        let store = store.clone();
        let mut sampler = sampler;
        std::thread::spawn(move || {
            let pushed = sampler.run(store.as_ref(), Duration::from_secs(5));
            (sampler, pushed)
        })
    };
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while store.produced().unwrap() == 0 {
        assert!(
            std::time::Instant::now() < deadline,
            "the sampler pushed nothing"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    store.request_stop().unwrap();
    let (mut sampler, pushed) = pushing.join().unwrap();
    assert!(pushed.unwrap() >= 1);
    assert_eq!(sampler.version(), Some(0));
    assert_eq!(sampler.collect().unwrap().run, new.run_id());
}

/// A segment is trained on with the inputs its behaviour policy saw: normalised with the
/// statistics of the version that acted, not with the trainer's, which took in the batch since.
/// So an update on segments of the current version starts at ratio 1: its first minibatch
/// (here the only one) measures no KL (about 1e-16, against 1.6e-6 with the trainer's statistics)
/// and clips nothing.
#[test]
fn segments_are_normalised_with_the_statistics_they_were_acted_with() {
    let (_, store, mut trainer, mut sampler) = small_run(&[
        "ppo.norm_obs=true",
        "ppo.update_epochs=1",
        "ppo.num_minibatches=1",
    ]);
    for _ in 0..8 {
        store.push(&sampler.collect().unwrap()).unwrap();
    }
    let update = trainer.step(&mut |_, _| Ok(())).unwrap();
    assert_eq!((update.segments, update.lag_max), (8, 0));
    let stats = &trainer.agent().stats().last_update;
    assert!(
        stats.approx_kl.abs() < 1e-10 && stats.clip_frac == 0.0,
        "the ratio moved before any step: approx_kl {}, clip_frac {}",
        stats.approx_kl,
        stats.clip_frac
    );
}

/// The second update of a run whose second batch was acted by the first version (lag 1), one
/// epoch of one minibatch so that its statistics are those of the forward before any step.
fn update_on_a_stale_batch(extra: &[&str]) -> jointppo::UpdateStats {
    let mut overrides = vec!["ppo.update_epochs=1", "ppo.num_minibatches=1"];
    overrides.extend(extra);
    let (_, store, mut trainer, mut sampler) = small_run(&overrides);
    for _ in 0..16 {
        store.push(&sampler.collect().unwrap()).unwrap();
    }
    assert_eq!(trainer.step(&mut |_, _| Ok(())).unwrap().lag_max, 0);
    let update = trainer.step(&mut |_, _| Ok(())).unwrap();
    assert_eq!((update.segments, update.lag_min, update.lag_max), (8, 1, 1));
    trainer.agent().stats().last_update.clone()
}

/// With `async.proximal` (the default) a stale batch's ratios are taken to the policy at the update's start,
/// so its first minibatch starts at ratio 1 (no KL, nothing clipped) where the ratio to the
/// behaviour policy has already moved; what the lag cost is measured as the behaviour KL, and
/// the weights respect their cap.
#[test]
fn a_proximal_update_clips_a_stale_batch_around_the_current_policy() {
    let behaviour = update_on_a_stale_batch(&["async.proximal=false"]);
    assert!(behaviour.proximal.is_none());
    assert!(
        behaviour.approx_kl > 1e-7,
        "the first version's update moved nothing (approx_kl {}): the test shows nothing",
        behaviour.approx_kl
    );

    let rebased = update_on_a_stale_batch(&[]);
    let measured = rebased
        .proximal
        .expect("a proximal update reports its re-basing");
    assert!(
        rebased.approx_kl.abs() < 1e-10 && rebased.clip_frac == 0.0,
        "the ratio to the proximal policy moved before any step: approx_kl {}, clip_frac {}",
        rebased.approx_kl,
        rebased.clip_frac
    );
    assert!(
        measured.behaviour_kl > 1e-7 && measured.weight_mean > 0.5 && measured.weight_mean <= 2.0,
        "{measured:?}"
    );

    let capped = update_on_a_stale_batch(&["async.proximal_weight_max=1"])
        .proximal
        .unwrap();
    assert!(
        capped.capped_frac > 0.0 && capped.weight_mean <= 1.0,
        "with the cap at 1 some weight is cut and none is above it: {capped:?}"
    );
}
