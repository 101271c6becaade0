//! The Agent API: input checking, checkpoints that resume bit-identically, corrupted
//! checkpoints, and learning on the built-in environments with each loss.

mod common;

use std::path::PathBuf;

use common::{config, run, step, Parts};
use jointppo::envs::VecEnv;
use jointppo::evaluate::episode_returns;
use jointppo::{Agent, Config, Error, LossKind};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn weights(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let ckpt = jointppo_policy::container::read(path).unwrap();
    let mut w: Vec<(String, Vec<u8>)> =
        ckpt.arrays.into_iter().map(|(k, v)| (k, v.bytes)).collect();
    w.sort();
    w
}

#[test]
fn checkpoint_round_trip_resumes_bit_identically() {
    for env in ["smoke", "code-lock"] {
        let cfg = config(
            env,
            &[
                "total_timesteps=4096",
                "num_envs=4",
                "num_steps=32",
                "ppo.num_minibatches=2",
            ],
        );
        let dir = tmp(&format!("resume-{env}"));
        // Straight run of 200 steps (six updates).
        let mut envs =
            VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
        let mut obs = envs.reset();
        let mut agent = Agent::new(cfg.clone()).unwrap();
        run(&mut agent, &mut envs, &mut obs, 200);
        agent.save(&dir.join("straight.safetensors")).unwrap();
        // The same run, saved after 90 steps (mid-rollout), reloaded, continued.
        let mut envs =
            VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
        let mut obs = envs.reset();
        let mut agent = Agent::new(cfg.clone()).unwrap();
        run(&mut agent, &mut envs, &mut obs, 90);
        agent.save(&dir.join("mid.safetensors")).unwrap();
        let env_state = envs.state();
        drop(agent);
        let mut agent = Agent::load(&dir.join("mid.safetensors")).unwrap();
        let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, 999).unwrap();
        envs.restore(&env_state).unwrap();
        run(&mut agent, &mut envs, &mut obs, 110);
        agent.save(&dir.join("resumed.safetensors")).unwrap();
        assert_eq!(agent.stats().updates, 6);
        assert_eq!(
            weights(&dir.join("straight.safetensors")),
            weights(&dir.join("resumed.safetensors")),
            "{env}: resumed run differs"
        );
        let straight = Agent::load(&dir.join("straight.safetensors")).unwrap();
        assert_eq!(straight.stats(), agent.stats());
        std::fs::remove_dir_all(dir).unwrap();
    }
}

/// A checkpoint of the format before updates moved into `observe` may hold a full rollout,
/// which its first `act` then trained on. Loading converts it: the pending update runs at load,
/// and `act` never trains.
#[test]
fn a_full_rollout_of_the_old_format_is_trained_on_at_load_and_act_never_trains() {
    let cfg = config(
        "code-lock",
        &[
            "total_timesteps=4096",
            "num_envs=3",
            "num_steps=9",
            "ppo.num_minibatches=2",
        ],
    );
    let dir = tmp("old-format");
    let path = dir.join("old.safetensors");
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
    let mut obs = envs.reset();
    let mut agent = Agent::new(cfg.clone()).unwrap();
    run(&mut agent, &mut envs, &mut obs, 8);
    assert_eq!(agent.stats().updates, 0);
    agent.save(&path).unwrap();
    // What the old format wrote after the 8th observe of a run of num_steps = 8.
    let mut parts = Parts::of(&jointppo_policy::container::read(&path).unwrap());
    let mut old: Config = serde_json::from_str(&parts.metadata["config"]).unwrap();
    old.num_steps = 8;
    let old = serde_json::to_string(&old).unwrap();
    parts.metadata.insert("config".into(), old);
    parts.write(&path);

    let mut loaded = Agent::load(&path).unwrap();
    assert_eq!(loaded.stats().updates, 1, "the pending update runs at load");
    assert!(!loaded.holds_rollout(), "and empties the rollout");
    assert_eq!(loaded.stats().global_step, 24);
    loaded.act(&obs, &envs.masks()).unwrap();
    assert_eq!(loaded.stats().updates, 1, "act does not train");
    assert!(loaded.awaiting_observe());
    std::fs::remove_dir_all(dir).unwrap();
}

/// Acting and saving at every kind of point: the update runs in the `observe` that completes a
/// rollout (and only there), and a save between `act` and `observe` resumes exactly.
#[test]
fn the_update_runs_in_observe_and_a_save_between_act_and_observe_resumes_exactly() {
    let cfg = config(
        "code-lock",
        &[
            "total_timesteps=4096",
            "num_envs=3",
            "num_steps=8",
            "ppo.num_minibatches=2",
        ],
    );
    let dir = tmp("between");
    let start = || {
        let envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
        (Agent::new(cfg.clone()).unwrap(), envs)
    };
    let (mut straight, mut envs) = start();
    let mut obs = envs.reset();
    let mut trained_at = Vec::new();
    for t in 1..=20 {
        if step(&mut straight, &mut envs, &mut obs) {
            trained_at.push(t);
        }
        let updates = straight.stats().updates as usize;
        assert_eq!(
            updates,
            t / 8,
            "only the observe that completes a rollout trains"
        );
    }
    assert_eq!(
        trained_at,
        vec![8, 16],
        "observe trains when a rollout is full"
    );
    // The same run, saved after the act of step 13 and loaded before its observe.
    let (mut agent, mut envs) = start();
    let mut obs = envs.reset();
    run(&mut agent, &mut envs, &mut obs, 12);
    let out = agent.act(&obs, &envs.masks()).unwrap();
    agent.save(&dir.join("between.safetensors")).unwrap();
    drop(agent);
    let mut agent = Agent::load(&dir.join("between.safetensors")).unwrap();
    assert!(
        agent.awaiting_observe(),
        "the loaded agent expects the step's observe"
    );
    assert!(matches!(
        agent.act(&obs, &envs.masks()),
        Err(Error::State(_))
    ));
    let outcome = envs.step(&out.actions);
    let (rewards, ends) = (&outcome.rewards, (&outcome.terminated, &outcome.truncated));
    agent
        .observe(
            rewards,
            ends.0,
            ends.1,
            &outcome.obs,
            Some(&outcome.final_obs),
        )
        .unwrap();
    obs = outcome.obs;
    run(&mut agent, &mut envs, &mut obs, 7);
    straight.save(&dir.join("straight.safetensors")).unwrap();
    agent.save(&dir.join("resumed.safetensors")).unwrap();
    assert_eq!(
        weights(&dir.join("straight.safetensors")),
        weights(&dir.join("resumed.safetensors")),
        "a save between act and observe changed the run"
    );
    assert_eq!(straight.stats(), agent.stats());
    std::fs::remove_dir_all(dir).unwrap();
}

/// Out of training mode an agent samples for any number of rows; a training agent acts on its
/// `num_envs` environments; greedy acting takes any number of rows in either mode.
#[test]
fn acting_takes_any_number_of_rows_unless_it_records_the_step() {
    let cfg = config("code-lock", &["num_envs=2"]);
    let mut agent = Agent::new(cfg).unwrap();
    let (d, m, k) = (
        agent.obs_dim(),
        agent.action_space().mask_len(),
        agent.action_space().n_sub(),
    );
    for rows in [1, 3] {
        let (obs, masks) = (vec![0.5; rows * d], vec![true; rows * m]);
        let greedy = agent.act_greedy(&obs, &masks).unwrap();
        assert_eq!(
            (greedy.actions.len(), greedy.values.len()),
            (rows * k, rows)
        );
        let err = agent.act(&obs, &masks).unwrap_err().to_string();
        assert!(err.contains("num_envs = 2"), "{err}");
        agent.set_training(false);
        let sampled = agent.act(&obs, &masks).unwrap();
        assert_eq!(
            (sampled.actions.len(), sampled.values.len()),
            (rows * k, rows)
        );
        agent.set_training(true);
    }
    assert!(!agent.awaiting_observe(), "nothing was recorded");
    let err = agent.act(&vec![0.5; d + 1], &[]).unwrap_err().to_string();
    assert!(err.contains("not a whole number of observations"), "{err}");
}

#[test]
fn act_and_observe_check_their_inputs() {
    let cfg = config("code-lock", &["num_envs=2"]);
    let mut agent = Agent::new(cfg.clone()).unwrap();
    let envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), 2, 1).unwrap();
    let (d, m) = (agent.obs_dim(), agent.action_space().mask_len());
    let masks = envs.masks();
    let next = vec![0.0; 2 * d];
    let msg = |e: Error| e.to_string();
    assert!(msg(agent.act(&vec![0.0; d], &masks).unwrap_err()).contains("obs"));
    let mut nan = vec![0.0; 2 * d];
    nan[3] = f32::NAN;
    assert!(msg(agent.act(&nan, &masks).unwrap_err()).contains("element 3"));
    assert!(msg(agent.act(&vec![0.0; 2 * d], &vec![true; m]).unwrap_err()).contains("masks"));
    assert!(matches!(
        agent.observe(&[0.0; 2], &[false; 2], &[false; 2], &next, None),
        Err(Error::State(_))
    ));
    agent.act(&vec![0.0; 2 * d], &masks).unwrap();
    assert!(matches!(
        agent.act(&vec![0.0; 2 * d], &masks),
        Err(Error::State(_))
    ));
    assert!(msg(agent
        .observe(&[0.0], &[false; 2], &[false; 2], &next, None)
        .unwrap_err())
    .contains("rewards"));
    assert!(msg(agent
        .observe(&[f32::INFINITY, 0.0], &[false; 2], &[false; 2], &next, None)
        .unwrap_err())
    .contains("rewards"));
    assert!(msg(agent
        .observe(&[0.0; 2], &[false; 2], &[false; 2], &next[1..], None)
        .unwrap_err())
    .contains("next_obs"));
    // After the errors the agent still works.
    agent
        .observe(
            &[1.0, 0.0],
            &[false; 2],
            &[true, false],
            &next,
            Some(&vec![0.0; 2 * d]),
        )
        .unwrap();
    agent.act(&vec![0.0; 2 * d], &masks).unwrap();
}

#[test]
fn corrupted_and_foreign_checkpoints_give_clear_errors() {
    let dir = tmp("corrupt");
    let cfg = config("smoke", &["num_envs=2"]);
    let agent = Agent::new(cfg).unwrap();
    let good = dir.join("good.safetensors");
    agent.save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let load_err = |name: &str, data: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, data).unwrap();
        match Agent::load(&p) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{name} loaded"),
        }
    };
    assert!(load_err("truncated.safetensors", &bytes[..bytes.len() / 2])
        .contains("truncated or corrupted"));
    assert!(load_err("tiny.safetensors", &bytes[..5]).contains("not a safetensors file"));
    assert!(
        load_err("garbage.safetensors", b"hello world, not a checkpoint")
            .contains("not a safetensors file")
    );
    let foreign = safetensors::serialize(
        Vec::<(String, safetensors::tensor::TensorView)>::new(),
        &None,
    )
    .unwrap();
    assert!(load_err("foreign.safetensors", &foreign).contains("not a jointppo checkpoint"));
    // A flipped byte inside the JSON config is caught when the config is parsed.
    let text = String::from_utf8_lossy(&bytes).replace("\"num_envs\":2", "\"num_envs\":\"x\"");
    assert!(load_err("badconfig.safetensors", text.as_bytes()).contains("config"));
    let missing = dir.join("missing.safetensors");
    assert!(Agent::load(&missing)
        .err()
        .unwrap()
        .to_string()
        .contains("missing.safetensors"));
    // The good file still loads, and a failed save leaves no torn file behind.
    Agent::load(&good).unwrap();
    assert!(agent.save(&dir.join("no/such\0dir/x.safetensors")).is_err());
    std::fs::remove_dir_all(dir).unwrap();
}

/// Trains from `cfg` and returns the mean return of greedy evaluation episodes.
fn train_and_evaluate(cfg: Config) -> (f64, f64) {
    let env_cfg = cfg.env.clone().unwrap();
    let mut envs = VecEnv::from_config(&env_cfg, cfg.num_envs, cfg.seed).unwrap();
    let mut obs = envs.reset();
    let mut agent = Agent::new(cfg.clone()).unwrap();
    let evaluate = |agent: &mut Agent| {
        let mut envs = VecEnv::from_config(&env_cfg, cfg.num_envs, 777).unwrap();
        let returns = episode_returns(agent, &mut envs, 64, true).unwrap();
        returns.iter().sum::<f64>() / returns.len() as f64
    };
    let before = evaluate(&mut agent);
    run(
        &mut agent,
        &mut envs,
        &mut obs,
        (cfg.total_timesteps as usize) / cfg.num_envs,
    );
    (before, evaluate(&mut agent))
}

#[test]
fn every_loss_learns_the_continuous_task() {
    for kind in LossKind::ALL {
        let cfg = config(
            "smoke",
            &[
                &format!("loss.kind={}", kind.name()),
                "total_timesteps=40960",
            ],
        );
        let (before, after) = train_and_evaluate(cfg);
        eprintln!("coupled-reach {kind:?}: greedy return {before:.2} -> {after:.2}");
        // A random policy scores about 3.5 and the untrained greedy one about 11.
        assert!(after > 13.0, "{kind:?}: return {before:.2} -> {after:.2}");
    }
}

#[test]
fn every_loss_learns_the_discrete_task() {
    for kind in LossKind::ALL {
        let cfg = config(
            "code-lock",
            &[
                &format!("loss.kind={}", kind.name()),
                "total_timesteps=30720",
            ],
        );
        let (before, after) = train_and_evaluate(cfg);
        eprintln!("code-lock {kind:?}: greedy return {before:.2} -> {after:.2}");
        // A random policy scores about 5.
        assert!(after > 16.0, "{kind:?}: return {before:.2} -> {after:.2}");
    }
}

#[test]
fn the_microrts_cnn_policy_acts_legally_and_trains() {
    let text = std::fs::read_to_string(format!(
        "{}/../../configs/paper-microrts.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let overrides: Vec<String> = [
        "num_envs=2",
        "num_steps=4",
        "ppo.num_minibatches=2",
        "ppo.update_epochs=1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let cfg = Config::from_toml_with_overrides(&text, &overrides).unwrap();
    let mut agent = Agent::new(cfg).unwrap();
    let (d, m) = (agent.obs_dim(), agent.action_space().mask_len());
    assert_eq!((d, m), (2700, 100 * 79));
    let mut rng = jointppo_policy::rng::Rng::new(4);
    for _ in 0..5 {
        let obs: Vec<f32> = (0..2 * d)
            .map(|_| (rng.uniform() < 0.1) as u8 as f32)
            .collect();
        let masks: Vec<bool> = (0..2 * m).map(|_| rng.uniform() < 0.3).collect();
        let out = agent.act(&obs, &masks).unwrap();
        for e in 0..2 {
            let cell = out.actions[e * 8] as usize;
            assert!(masks[e * m + cell], "an illegal source cell");
            let types = &masks[e * m + 100 + cell * 78..][..6];
            assert_eq!(
                out.active[e * 8 + 1],
                types.iter().any(|&t| t),
                "the type head is active when it has a legal type"
            );
            if out.active[e * 8 + 1] {
                assert!(
                    types[out.actions[e * 8 + 1] as usize],
                    "an illegal action type"
                );
            }
        }
        agent
            .observe(&[1.0, 0.0], &[false, false], &[false, false], &obs, None)
            .unwrap();
    }
    assert_eq!(agent.stats().updates, 1, "one PPO update through the CNN");
    assert!(agent.stats().last_update.policy_loss.is_finite());
}

#[test]
fn w_follows_its_schedule_from_the_first_update_to_the_last() {
    let cfg = config(
        "smoke",
        &[
            "loss.kind=mix-ratio",
            "loss.w=0",
            "loss.w_final=1",
            "num_envs=2",
            "num_steps=32",
            "total_timesteps=320",
            "ppo.num_minibatches=2",
        ],
    );
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
    let mut obs = envs.reset();
    let mut agent = Agent::new(cfg).unwrap();
    let mut ws = Vec::new();
    for _ in 0..5 {
        run(&mut agent, &mut envs, &mut obs, 32);
        ws.push(agent.stats().last_update.w);
    }
    assert_eq!(ws, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
}

#[test]
fn the_committed_model_still_loads() {
    // Written by an earlier version: checkpoints must stay readable as the state grows.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/microrts-10x10-coacai.safetensors");
    let agent = Agent::load(&path).unwrap();
    assert!(agent.stats().updates > 0);
}

#[test]
fn a_checkpoint_resumes_with_other_hyperparameters_but_not_other_shapes() {
    let cfg = config("smoke", &["num_envs=2", "num_steps=16"]);
    let dir = tmp("overrides");
    let path = dir.join("agent.safetensors");
    let agent = Agent::new(cfg.clone()).unwrap();
    agent.save(&path).unwrap();
    let (resumed, _) = Agent::load_overriding(
        &path,
        &[
            "ppo.learning_rate=0.001".into(),
            "total_timesteps=99999".into(),
        ],
    )
    .unwrap();
    assert_eq!(resumed.config().ppo.learning_rate, 0.001);
    assert_eq!(resumed.config().total_timesteps, 99999);
    assert_eq!(resumed.config().network, cfg.network);
    for (o, key) in [
        ("num_envs=3", "num_envs"),
        ("num_steps=8", "num_steps"),
        ("network.hidden=[32]", "network"),
        ("ppo.learning_rate=-1", "ppo.learning_rate"),
        ("no_such_key=1", "no_such_key"),
    ] {
        let Err(e) = Agent::load_overriding(&path, &[o.to_string()]) else {
            panic!("{o} was taken");
        };
        assert!(e.to_string().contains(key), "{o}: {e}");
    }
}

#[test]
fn a_time_budget_is_judged_by_the_clock_at_the_end_of_the_last_update() {
    // A budget of 1.2 s: the first update ends well within it.
    let cfg = config(
        "smoke",
        &[
            "minutes=0.02",
            "num_envs=4",
            "num_steps=8",
            "total_timesteps=100000000",
        ],
    );
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
    let mut obs = envs.reset();
    let mut agent = Agent::new(cfg).unwrap();
    while !step(&mut agent, &mut envs, &mut obs) {}
    let first = agent.seconds_at_update();
    assert!(first < 1.2, "the first update ended at {first} s");
    // The budget passes between updates: the run goes on to its next update, whose metrics
    // line (at `seconds_at_update`) is the first to reach the budget, and stops there.
    std::thread::sleep(std::time::Duration::from_millis(1300));
    assert!(agent.train_seconds() >= 1.2);
    assert!(
        !agent.budget_spent(),
        "stopped after an update at {first} s"
    );
    while !step(&mut agent, &mut envs, &mut obs) {}
    assert!(agent.seconds_at_update() >= 1.2);
    assert!(agent.budget_spent());
}
