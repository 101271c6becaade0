//! The environments' interface: spaces, options and their errors, seeded reset noise, and
//! state/restore continuing a trajectory bit for bit.

use jointppo::envs::Env;
use jointppo_mujoco::{make, BodyRef, EnvSpec, Error, MujocoEnv, Options, ENV_IDS};

fn env(id: &str, options: &Options, seed: u64) -> MujocoEnv {
    EnvSpec::new(id, options).unwrap().make(seed).unwrap()
}

/// Actions in [-1, 1] that change every step, the same for every run.
fn action(t: usize, dim: usize) -> Vec<f64> {
    (0..dim)
        .map(|i| ((t * 7 + i * 3) as f64 * 0.37).sin())
        .collect()
}

#[test]
fn spaces_are_gymnasiums() {
    let expected = [
        ("HalfCheetah-v4", 17, 6),
        ("Hopper-v4", 11, 3),
        ("Walker2d-v4", 17, 6),
        ("Ant-v4", 27, 8),
        ("Swimmer-v4", 8, 2),
        ("Humanoid-v4", 376, 17),
        ("InvertedPendulum-v4", 4, 1),
        ("InvertedDoublePendulum-v4", 11, 1),
        ("Reacher-v4", 11, 2),
        ("HumanoidStandup-v4", 376, 17),
        ("HalfCheetah-v5", 17, 6),
        ("Hopper-v5", 11, 3),
        ("Walker2d-v5", 17, 6),
        ("Ant-v5", 105, 8),
        ("Swimmer-v5", 8, 2),
        ("Humanoid-v5", 348, 17),
        ("InvertedPendulum-v5", 4, 1),
        ("InvertedDoublePendulum-v5", 9, 1),
        ("Reacher-v5", 10, 2),
        ("Pusher-v5", 23, 7),
        ("HumanoidStandup-v5", 348, 17),
    ];
    assert_eq!(ENV_IDS.len(), expected.len());
    for (id, obs_dim, action_dim) in expected {
        assert!(ENV_IDS.contains(&id), "{id}");
        let mut env = make(id, &Options::default(), 0).unwrap();
        assert_eq!(env.obs_dim(), obs_dim, "{id}");
        assert_eq!(env.reset().len(), obs_dim, "{id}");
        assert_eq!(
            env.action_space(),
            jointppo::ActionSpace::Continuous { dim: action_dim },
            "{id}"
        );
        assert!(env.masks().is_empty());
    }
    let with = |options: Options| EnvSpec::new("Ant-v4", &options).unwrap().obs_dim();
    let contact = Options {
        use_contact_forces: Some(true),
        ..Options::default()
    };
    assert_eq!(with(contact.clone()), 111);
    let positions = Options {
        exclude_current_positions_from_observation: Some(false),
        ..contact
    };
    assert_eq!(with(positions), 113);
    let v5 = |id: &str, options: Options| EnvSpec::new(id, &options).unwrap().obs_dim();
    let no_contact = Options {
        include_cfrc_ext_in_observation: Some(false),
        ..Options::default()
    };
    assert_eq!(v5("Ant-v5", no_contact.clone()), 27);
    assert_eq!(v5("Humanoid-v5", no_contact.clone()), 348 - 78);
    assert_eq!(v5("HumanoidStandup-v5", no_contact), 348 - 78);
}

#[test]
fn time_limits_are_gymnasiums() {
    let limit = |id: &str| {
        let mut env = env(id, &Options::default(), 0);
        env.reset_f64();
        let dim = env.action_dim();
        (1..)
            .find(|_: &usize| env.try_step(&vec![0.0; dim]).unwrap().truncated)
            .unwrap()
    };
    assert_eq!(limit("Reacher-v5"), 50);
    assert_eq!(limit("Pusher-v5"), 100);
    assert_eq!(limit("Swimmer-v5"), 1000);
}

#[test]
fn action_bounds_are_the_control_ranges() {
    assert_eq!(
        env("Humanoid-v4", &Options::default(), 0).action_bounds(),
        vec![[-0.4, 0.4]; 17]
    );
    assert_eq!(
        env("Hopper-v4", &Options::default(), 0).action_bounds(),
        vec![[-1.0, 1.0]; 3]
    );
}

#[test]
fn unknown_ids_and_options_are_errors() {
    let err = make("Hopper-v3", &Options::default(), 0).err().unwrap();
    assert!(matches!(err, Error::UnknownEnv { .. }));
    assert!(err.to_string().contains("Walker2d-v4"), "{err}");
    assert!(err.to_string().contains("Pusher-v5"), "{err}");

    let err = make("Pusher-v4", &Options::default(), 0).err().unwrap();
    assert!(matches!(err, Error::Refused { .. }), "{err}");
    assert!(err.to_string().contains("mujoco<3"), "{err}");

    // Options of the other version name the option and the id.
    let wrong_version = [
        (
            "HalfCheetah-v4",
            "frame_skip",
            Options {
                frame_skip: Some(2),
                ..Options::default()
            },
        ),
        (
            "Ant-v5",
            "use_contact_forces",
            Options {
                use_contact_forces: Some(true),
                ..Options::default()
            },
        ),
        (
            "Humanoid-v4",
            "include_cvel_in_observation",
            Options {
                include_cvel_in_observation: Some(false),
                ..Options::default()
            },
        ),
        (
            "Reacher-v4",
            "reward_dist_weight",
            Options {
                reward_dist_weight: Some(2.0),
                ..Options::default()
            },
        ),
    ];
    for (id, name, options) in &wrong_version {
        let err = make(id, options, 0).err().unwrap().to_string();
        assert!(err.contains(name) && err.contains(id), "{err}");
    }
    let (id, _, options) = &wrong_version[0];
    let err = make(id, options, 0).err().unwrap().to_string();
    assert!(
        err.contains("(frame_skip is an option of HalfCheetah-v5)"),
        "{err}"
    );

    // reset_noise_scale = 0 is everyone's; other values only where Gymnasium has the option.
    let noise = |scale| Options {
        reset_noise_scale: Some(scale),
        ..Options::default()
    };
    for id in ENV_IDS {
        assert!(make(id, &noise(0.0), 0).is_ok(), "{id}");
    }
    let err = make("Reacher-v5", &noise(0.1), 0)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("reset_noise_scale") && err.contains("Reacher-v5"),
        "{err}"
    );
    assert!(make("InvertedPendulum-v5", &noise(0.1), 0).is_ok());

    let bad_body = Options {
        main_body: Some(BodyRef::Name("tail".into())),
        ..Options::default()
    };
    let err = make("Ant-v5", &bad_body, 0).err().unwrap().to_string();
    assert!(err.contains("main_body") && err.contains("tail"), "{err}");
    let body = |body| Options {
        main_body: Some(body),
        ..Options::default()
    };
    let err = make("Ant-v5", &body(BodyRef::Index(99)), 0).err().unwrap();
    assert!(err.to_string().contains("body 99 does not exist"), "{err}");
    // Body 1 is the torso, by index or by name.
    let run = |options: &Options| {
        let mut env = env("Ant-v5", options, 4);
        env.reset_f64();
        env.try_step(&action(0, 8)).unwrap()
    };
    let by_index = run(&body(BodyRef::Index(1)));
    assert_eq!(by_index, run(&body(BodyRef::Name("torso".into()))));
    assert_eq!(by_index, run(&Options::default()));

    let contact = Options {
        use_contact_forces: Some(true),
        ..Options::default()
    };
    let err = make("Humanoid-v4", &contact, 0).err().unwrap().to_string();
    assert!(
        err.contains("use_contact_forces") && err.contains("Humanoid-v4"),
        "{err}"
    );

    let bad = [
        Options {
            reset_noise_scale: Some(-0.1),
            ..Options::default()
        },
        Options {
            ctrl_cost_weight: Some(f64::NAN),
            ..Options::default()
        },
        Options {
            healthy_z_range: Some([2.0, 1.0]),
            ..Options::default()
        },
        Options {
            max_episode_steps: Some(0),
            ..Options::default()
        },
        Options {
            frame_skip: Some(0),
            ..Options::default()
        },
    ];
    for options in bad {
        let err = make("Walker2d-v5", &options, 0).err().unwrap();
        assert!(matches!(err, Error::Option { .. }), "{err}");
    }
}

#[test]
fn xml_file_is_found_as_gymnasium_finds_it() {
    let models = EnvSpec::new("Walker2d-v5", &Options::default())
        .unwrap()
        .model_path()
        .parent()
        .unwrap()
        .to_path_buf();
    let xml = |path: &str| Options {
        xml_file: Some(path.into()),
        ..Options::default()
    };
    let spec = EnvSpec::new("Walker2d-v5", &xml("walker2d.xml")).unwrap();
    assert_eq!(spec.model_path(), models.join("walker2d.xml"));
    let absolute = models.join("walker2d.xml");
    let spec = EnvSpec::new("Walker2d-v5", &xml(absolute.to_str().unwrap())).unwrap();
    assert_eq!(spec.model_path(), absolute);
    let err = make("Walker2d-v5", &xml("./no/such/walker.xml"), 0)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("MuJoCo model ./no/such/walker.xml not found"),
        "{err}"
    );
}

#[test]
fn missing_models_are_a_clear_error() {
    let options = Options {
        models_dir: Some("/nonexistent/models".into()),
        ..Options::default()
    };
    let err = make("Swimmer-v4", &options, 0).err().unwrap().to_string();
    assert!(err.contains("/nonexistent/models/swimmer.xml"), "{err}");
    assert!(err.contains("scripts/setup"), "{err}");
}

#[test]
fn bad_actions_are_errors() {
    let mut env = env("Hopper-v4", &Options::default(), 0);
    env.reset_f64();
    let err = env.try_step(&[0.0, 0.0]).unwrap_err().to_string();
    assert!(err.contains("has 2 elements, expected 3"), "{err}");
    let err = env
        .try_step(&[0.0, f64::INFINITY, 0.0])
        .unwrap_err()
        .to_string();
    assert!(err.contains("element 1 is inf"), "{err}");
}

#[test]
fn reset_noise_follows_the_seed_and_scale() {
    let noiseless = Options {
        reset_noise_scale: Some(0.0),
        ..Options::default()
    };
    let scale = 0.005; // Hopper's default, uniform for positions and velocities
    let base = env("Hopper-v4", &noiseless, 0).reset_f64();
    let a = env("Hopper-v4", &Options::default(), 1).reset_f64();
    let b = env("Hopper-v4", &Options::default(), 1).reset_f64();
    let c = env("Hopper-v4", &Options::default(), 2).reset_f64();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a, base);
    for (x, x0) in a.iter().zip(&base) {
        assert!((x - x0).abs() <= scale, "{x} vs {x0}");
    }
    // A second episode draws new noise from the same stream.
    let mut env = env("Hopper-v4", &Options::default(), 1);
    assert_eq!(env.reset_f64(), a);
    assert_ne!(env.reset_f64(), a);
}

#[test]
fn the_time_limit_truncates() {
    let options = Options {
        max_episode_steps: Some(5),
        ..Options::default()
    };
    let mut env = env("Swimmer-v4", &options, 0);
    env.reset_f64();
    let truncated: Vec<bool> = (0..6)
        .map(|t| env.try_step(&action(t, 2)).unwrap().truncated)
        .collect();
    assert_eq!(truncated, [false, false, false, false, true, true]);
    env.reset_f64();
    assert!(!env.try_step(&action(0, 2)).unwrap().truncated);
}

/// Restoring a saved state continues exactly, through episode ends and reset noise, also for
/// the environments whose reward reads positions that lag the state.
#[test]
fn restore_continues_bit_for_bit() {
    let contact = Options {
        use_contact_forces: Some(true),
        ..Options::default()
    };
    let cases = [
        ("Ant-v4", contact),
        ("Humanoid-v4", Options::default()),
        ("Hopper-v4", Options::default()),
        ("Reacher-v4", Options::default()),
        ("Ant-v5", Options::default()),
        ("InvertedDoublePendulum-v5", Options::default()),
    ];
    for (id, options) in cases {
        let run = |env: &mut MujocoEnv, from: usize| -> Vec<(Vec<f64>, f64, bool)> {
            (from..from + 40)
                .map(|t| {
                    let step = env.try_step(&action(t, env.action_dim())).unwrap();
                    let obs = if step.terminated || step.truncated {
                        env.reset_f64()
                    } else {
                        step.obs
                    };
                    (obs, step.reward, step.terminated)
                })
                .collect()
        };
        let mut original = env(id, &options, 5);
        original.reset_f64();
        run(&mut original, 0);
        let saved = Env::state(&original);
        let expected = run(&mut original, 40);
        let mut restored = env(id, &options, 99);
        Env::restore(&mut restored, &saved).unwrap();
        assert!(
            run(&mut restored, 40) == expected,
            "{id}: the restored run diverged"
        );
    }
}

#[test]
fn restore_refuses_another_environments_state() {
    let saved = env("Hopper-v4", &Options::default(), 0).state();
    let mut walker = env("Walker2d-v4", &Options::default(), 0);
    let err = walker.restore(&saved).unwrap_err().to_string();
    assert!(err.contains("Hopper-v4"), "{err}");
    assert!(walker.restore(&serde_json::json!({"id": 3})).is_err());
}

/// Reacher's target is uniform in the disk of radius 0.2, Pusher's cylinder in its rectangle
/// but away from the goal; with `reset_noise_scale = 0` both start where the model puts them.
#[test]
fn targets_are_drawn_as_gymnasium_draws_them() {
    let noiseless = Options {
        reset_noise_scale: Some(0.0),
        ..Options::default()
    };
    for id in ["Reacher-v4", "Reacher-v5", "Pusher-v5"] {
        let spec = EnvSpec::new(id, &noiseless).unwrap();
        let mut env = spec.make(3).unwrap();
        env.reset_f64();
        let initial = env.state();
        env.reset_f64();
        assert_eq!(env.state()["physics"], initial["physics"], "{id}");
    }
    let mut reacher = env("Reacher-v5", &Options::default(), 1);
    let mut in_outer_ring = 0;
    for _ in 0..500 {
        let obs = reacher.reset_f64();
        let (x, y) = (obs[4], obs[5]);
        let r = x.hypot(y);
        assert!(r < 0.2, "target at radius {r}");
        in_outer_ring += usize::from(r > 0.1);
        // Joint velocities within 0.005, the target's zero.
        assert!(obs[6].abs() <= 0.005 && obs[7].abs() <= 0.005, "{obs:?}");
    }
    // Uniform in the disk: three quarters of the area lies beyond radius 0.1.
    assert!((325..425).contains(&in_outer_ring), "{in_outer_ring}");

    let mut pusher = env("Pusher-v5", &Options::default(), 1);
    let goal = pusher.reset_f64()[20..23].to_vec();
    for _ in 0..200 {
        let obs = pusher.reset_f64();
        assert_eq!(obs[..7], [0.0; 7], "the arm starts from its initial pose");
        assert_eq!(obs[20..23], goal[..], "the goal does not move");
        let (dx, dy) = (obs[17] - goal[0], obs[18] - goal[1]);
        assert!(dx.hypot(dy) > 0.17, "cylinder {dx}, {dy} from the goal");
    }
}

/// The reset noise of every id has Gymnasium's default scale and distribution: positions
/// uniform in `±scale`, velocities uniform in `±scale` or `scale` times a standard normal
/// (Reacher: its joints' positions `±0.1` and velocities `±0.005`, the target's none; Pusher:
/// its arm's velocities `±0.005`, no position noise).
#[test]
fn reset_noise_has_gymnasiums_scales() {
    enum Velocity {
        Uniform(f64),
        Normal(f64),
    }
    use Velocity::{Normal, Uniform};
    // id, how many leading qpos/qvel entries are noisy (all if None), position scale, velocity
    let expected = [
        ("HalfCheetah-v4", None, 0.1, Normal(0.1)),
        ("Hopper-v4", None, 5e-3, Uniform(5e-3)),
        ("Walker2d-v4", None, 5e-3, Uniform(5e-3)),
        ("Ant-v4", None, 0.1, Normal(0.1)),
        ("Swimmer-v4", None, 0.1, Uniform(0.1)),
        ("Humanoid-v4", None, 1e-2, Uniform(1e-2)),
        ("HalfCheetah-v5", None, 0.1, Normal(0.1)),
        ("Hopper-v5", None, 5e-3, Uniform(5e-3)),
        ("Walker2d-v5", None, 5e-3, Uniform(5e-3)),
        ("Ant-v5", None, 0.1, Normal(0.1)),
        ("Swimmer-v5", None, 0.1, Uniform(0.1)),
        ("Humanoid-v5", None, 1e-2, Uniform(1e-2)),
        ("InvertedPendulum-v4", None, 0.01, Uniform(0.01)),
        ("InvertedPendulum-v5", None, 0.01, Uniform(0.01)),
        ("InvertedDoublePendulum-v4", None, 0.1, Normal(0.1)),
        ("InvertedDoublePendulum-v5", None, 0.1, Normal(0.1)),
        ("HumanoidStandup-v4", None, 1e-2, Uniform(1e-2)),
        ("HumanoidStandup-v5", None, 1e-2, Uniform(1e-2)),
        ("Reacher-v4", Some(2), 0.1, Uniform(0.005)),
        ("Reacher-v5", Some(2), 0.1, Uniform(0.005)),
        ("Pusher-v5", Some(7), 0.0, Uniform(0.005)),
    ];
    let resets = 400;
    for (id, noisy, pos_scale, velocity) in expected {
        let mut env = env(id, &Options::default(), 11);
        let qpos0 = EnvSpec::new(id, &Options::default())
            .unwrap()
            .make(0)
            .unwrap()
            .qpos()
            .to_vec();
        let (mut pos_max, mut vel_max, mut vel_squares, mut n) = (0.0f64, 0.0f64, 0.0, 0);
        for _ in 0..resets {
            env.reset_f64();
            let k = noisy.unwrap_or(qpos0.len());
            for (q, q0) in env.qpos()[..k].iter().zip(&qpos0) {
                pos_max = pos_max.max((q - q0).abs());
            }
            let k = noisy.unwrap_or(env.qvel().len());
            for v in &env.qvel()[..k] {
                vel_max = vel_max.max(v.abs());
                vel_squares += v * v;
                n += 1;
            }
            let (qpos, qvel) = (env.qpos().to_vec(), env.qvel().to_vec());
            if id.starts_with("Reacher") {
                assert_eq!(qvel[2..], [0.0; 2], "{id}: the target stands still");
            }
            if id.starts_with("Pusher") {
                assert_eq!(qpos[..7], qpos0[..7], "{id}: the arm starts at rest pose");
                assert_eq!(qvel[7..], [0.0; 4], "{id}: cylinder and goal stand still");
            }
        }
        assert!(
            pos_max <= pos_scale,
            "{id}: position noise {pos_max} > {pos_scale}"
        );
        assert!(
            pos_max >= 0.95 * pos_scale,
            "{id}: position noise {pos_max}"
        );
        let rms = (vel_squares / n as f64).sqrt();
        match velocity {
            Uniform(scale) => {
                assert!(vel_max <= scale, "{id}: velocity noise {vel_max} > {scale}");
                let expected = scale / 3f64.sqrt();
                assert!((rms / expected - 1.0).abs() < 0.1, "{id}: rms {rms}");
            }
            Normal(scale) => {
                assert!(vel_max > 2.0 * scale, "{id}: velocity noise {vel_max}");
                assert!((rms / scale - 1.0).abs() < 0.1, "{id}: rms {rms}");
            }
        }
    }
}
