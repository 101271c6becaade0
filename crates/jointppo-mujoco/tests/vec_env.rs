//! The vectorised environment: the same results on any number of threads, Gymnasium's
//! auto-reset convention, action clipping, errors, and state/restore.

use jointppo::envs::VecStep;
use jointppo_mujoco::{EnvSpec, Options, VecEnv};
use jointppo_policy::rng::Rng;

const N: usize = 5;

fn actions(t: usize, n: usize, dim: usize, scale: f32) -> Vec<f32> {
    (0..n * dim)
        .map(|i| scale * ((t * 31 + i * 7) as f32 * 0.61).sin())
        .collect()
}

fn run(envs: &mut VecEnv, steps: usize) -> Vec<VecStep> {
    let dim = envs.action_space().n_sub();
    (0..steps)
        .map(|t| envs.step(&actions(t, envs.len(), dim, 1.0)).unwrap())
        .collect()
}

fn same(a: &[VecStep], b: &[VecStep]) -> bool {
    a.iter().zip(b).all(|(x, y)| {
        x.obs == y.obs
            && x.rewards == y.rewards
            && x.terminated == y.terminated
            && x.truncated == y.truncated
            && x.final_obs == y.final_obs
    })
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let spec = EnvSpec::new("Hopper-v4", &Options::default()).unwrap();
    let mut reference = None;
    for threads in [1, 2, 3, N] {
        let mut envs = VecEnv::from_spec(&spec, N, 11, threads).unwrap();
        assert_eq!(envs.threads(), threads);
        let first = envs.reset();
        let steps = run(&mut envs, 60);
        let (ref_first, ref_steps) =
            reference.get_or_insert_with(|| (first.clone(), steps.clone()));
        assert_eq!(&first, ref_first, "{threads} threads");
        assert!(same(&steps, ref_steps), "{threads} threads");
    }
}

/// Each row is what a single environment seeded as the core's `VecEnv` seeds it gives, with an
/// ended episode's last observation in `final_obs` and the next episode's first in `obs`.
#[test]
fn ended_episodes_reset_with_gymnasiums_final_observation() {
    let spec = EnvSpec::new("Hopper-v4", &Options::default()).unwrap();
    let mut envs = VecEnv::from_spec(&spec, N, 3, 2).unwrap();
    let mut rng = Rng::new(3);
    let mut singles: Vec<_> = (0..N)
        .map(|i| spec.make(rng.fork(i as u64).next_u64()).unwrap())
        .collect();
    let obs_dim = spec.obs_dim();
    let reset: Vec<f32> = singles
        .iter_mut()
        .flat_map(|e| e.reset_f64())
        .map(|x| x as f32)
        .collect();
    assert_eq!(envs.reset(), reset);
    let mut ended = 0;
    for (t, step) in run(&mut envs, 80).into_iter().enumerate() {
        let all = actions(t, N, 3, 1.0);
        for (i, single) in singles.iter_mut().enumerate() {
            let action: Vec<f64> = all[i * 3..(i + 1) * 3].iter().map(|&a| a as f64).collect();
            let s = single.try_step(&action).unwrap();
            let row = i * obs_dim..(i + 1) * obs_dim;
            let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
            assert_eq!(step.rewards[i], s.reward as f32);
            assert_eq!(step.terminated[i], s.terminated);
            if s.terminated || s.truncated {
                ended += 1;
                assert_eq!(step.final_obs[row.clone()], f32s(&s.obs));
                assert_eq!(step.obs[row], f32s(&single.reset_f64()));
            } else {
                assert_eq!(step.obs[row.clone()], f32s(&s.obs));
                assert!(step.final_obs[row].iter().all(|&x| x == 0.0));
            }
        }
    }
    assert!(ended >= N, "only {ended} episodes ended");
}

#[test]
fn actions_are_clipped_to_the_space() {
    let spec = EnvSpec::new("Walker2d-v4", &Options::default()).unwrap();
    let mut wild = VecEnv::from_spec(&spec, 2, 0, 2).unwrap();
    let mut tame = VecEnv::from_spec(&spec, 2, 0, 2).unwrap();
    assert_eq!(wild.reset(), tame.reset());
    for t in 0..20 {
        let big = actions(t, 2, 6, 5.0);
        let clipped: Vec<f32> = big.iter().map(|a| a.clamp(-1.0, 1.0)).collect();
        let (a, b) = (wild.step(&big).unwrap(), tame.step(&clipped).unwrap());
        assert_eq!((a.obs, a.rewards), (b.obs, b.rewards));
    }
}

#[test]
fn bad_input_is_an_error() {
    assert!(VecEnv::new("Hopper-v4", &Options::default(), 0, 0).is_err());
    assert!(VecEnv::new("Nope-v4", &Options::default(), 2, 0).is_err());
    let mut envs = VecEnv::new("Hopper-v4", &Options::default(), 2, 0).unwrap();
    envs.reset();
    let err = envs.step(&[0.0; 5]).unwrap_err().to_string();
    assert!(err.contains("has 5 elements, expected 6"), "{err}");
    let mut nan = vec![0.0; 6];
    nan[4] = f32::NAN;
    let err = envs.step(&nan).unwrap_err().to_string();
    assert!(err.contains("element 1 of environment 1 is NaN"), "{err}");
    assert!(envs.restore(&serde_json::json!([])).is_err());
}

#[test]
fn restore_continues_on_any_thread_count() {
    let spec = EnvSpec::new("HalfCheetah-v4", &Options::default()).unwrap();
    let mut original = VecEnv::from_spec(&spec, N, 8, 2).unwrap();
    original.reset();
    run(&mut original, 10);
    let saved = original.state();
    let expected = run(&mut original, 10);
    let mut restored = VecEnv::from_spec(&spec, N, 0, 3).unwrap();
    restored.restore(&saved).unwrap();
    assert!(same(&run(&mut restored, 10), &expected));
}
