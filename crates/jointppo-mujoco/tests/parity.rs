//! Parity with Gymnasium 1.2.2: every fixture of tests/fixtures/mujoco (recorded by its
//! generate.py on the same libmujoco) replayed here gives the same observations, rewards,
//! terminations and truncations, within 1e-9. Each starts from the model's initial state
//! (`reset_noise_scale = 0`), or from a state Gymnasium reset to at random (targets included),
//! set after the reset as Gymnasium's `set_state` does.

use std::path::PathBuf;

use jointppo_mujoco::{EnvSpec, Options};
use serde::Deserialize;

const TOLERANCE: f64 = 1e-9;

#[derive(Deserialize)]
struct Fixture {
    env: String,
    options: Options,
    max_episode_steps: usize,
    /// The state to set after the reset, if not the reset's own.
    set_state: Option<State>,
    actions: Vec<Vec<f64>>,
    /// `(step, observation)`; step 0 is the reset observation.
    obs: Vec<(usize, Vec<f64>)>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

#[derive(Deserialize)]
struct State {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

fn fixtures() -> Vec<(String, Fixture)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/mujoco");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|path| {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            (name, serde_json::from_str(&text).unwrap())
        })
        .collect()
}

fn assert_close(case: &str, what: &str, ours: &[f64], theirs: &[f64]) {
    assert_eq!(ours.len(), theirs.len(), "{case}: {what} length");
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        assert!(
            (a - b).abs() <= TOLERANCE,
            "{case}: {what}[{i}] is {a}, Gymnasium has {b} (difference {:e})",
            (a - b).abs()
        );
    }
}

#[test]
fn every_environment_has_fixtures() {
    let cases = fixtures();
    for id in jointppo_mujoco::ENV_IDS {
        assert!(
            cases.iter().any(|(_, f)| f.env == id),
            "no fixture for {id}"
        );
    }
}

#[test]
fn environments_match_gymnasium() {
    for (case, fixture) in fixtures() {
        let options = Options {
            max_episode_steps: Some(fixture.max_episode_steps),
            ..fixture.options
        };
        let mut env = EnvSpec::new(&fixture.env, &options)
            .and_then(|spec| spec.make(0))
            .unwrap_or_else(|e| panic!("{case}: {e}"));
        let mut recorded = fixture.obs.iter().peekable();
        let mut check_obs = |t: usize, obs: &[f64]| {
            if let Some((_, expected)) = recorded.next_if(|(step, _)| *step == t) {
                assert_close(&case, &format!("obs after step {t}"), obs, expected);
            }
        };
        let mut obs = env.reset_f64();
        if let Some(state) = &fixture.set_state {
            obs = env.set_state(&state.qpos, &state.qvel).unwrap();
        }
        check_obs(0, &obs);
        for (t, action) in fixture.actions.iter().enumerate() {
            let step = env.try_step(action).unwrap();
            let what = format!("step {}", t + 1);
            assert_close(
                &case,
                &format!("reward of {what}"),
                &[step.reward],
                &[fixture.reward[t]],
            );
            assert_eq!(
                step.terminated, fixture.terminated[t],
                "{case}: terminated, {what}"
            );
            assert_eq!(
                step.truncated, fixture.truncated[t],
                "{case}: truncated, {what}"
            );
            check_obs(t + 1, &step.obs);
        }
        assert!(
            recorded.next().is_none(),
            "{case}: observations left unchecked"
        );
    }
}
