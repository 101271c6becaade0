//! Configuration: presets parse, and bad documents are reported with the key path.

use jointppo::{Config, Error};

const BASE: &str = r#"
total_timesteps = 1000
num_envs = 2
num_steps = 64
[env]
id = "coupled-reach"
"#;

fn err(doc: &str, overrides: &[&str]) -> (String, String) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match Config::from_toml_with_overrides(doc, &overrides) {
        Err(Error::Policy(jointppo_policy::Error::Config { path, reason })) => (path, reason),
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn every_preset_is_valid() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            // Hyperparameter-only presets are completed with an environment.
            let complete = text.contains("[env]") || text.contains("obs_dim");
            let overrides = if complete {
                vec![]
            } else {
                vec!["env.id=coupled-reach".to_string()]
            };
            Config::from_toml_with_overrides(&text, &overrides)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            seen += 1;
        }
    }
    assert!(seen >= 4, "expected the presets in configs/, found {seen}");
}

#[test]
fn unknown_keys_are_named_with_their_path() {
    let (path, reason) = err(&format!("{BASE}[ppo]\nlearnin_rate = 0.1\n"), &[]);
    assert_eq!(path, "ppo.learnin_rate");
    assert!(
        reason.contains("unknown field") && reason.contains("learning_rate"),
        "{reason}"
    );
    let (path, reason) = err(&format!("bogus = 1\n{BASE}"), &[]);
    assert!(reason.contains("bogus"), "{path}: {reason}");
}

#[test]
fn wrong_types_are_named_with_their_path() {
    let (path, reason) = err(&format!("{BASE}[ppo]\ngamma = \"high\"\n"), &[]);
    assert_eq!(path, "ppo.gamma");
    assert!(reason.contains("invalid type"), "{reason}");
    let (path, _) = err(&format!("{BASE}[loss]\nkind = \"joint\"\n"), &[]);
    assert_eq!(path, "loss.kind");
}

#[test]
fn out_of_range_values_are_named_with_their_path() {
    for (key, value) in [
        ("ppo.gamma", "1.5"),
        ("ppo.gae_lambda", "-0.1"),
        ("ppo.learning_rate", "0"),
        ("ppo.num_minibatches", "1000"),
        ("loss.w", "1.2"),
        ("loss.clip_coef", "0"),
        ("loss.clip_coef", "inf"),
        ("loss.w_final", "-0.5"),
        ("loss.dual_clip", "1.1"),
        ("num_envs", "0"),
        ("env.dim", "0"),
    ] {
        let (path, reason) = err(BASE, &[&format!("{key}={value}")]);
        assert_eq!(path, key, "{reason}");
    }
}

#[test]
fn overrides_set_nested_keys_and_parse_values() {
    let cfg = Config::from_toml_with_overrides(
        BASE,
        &[
            "loss.kind=mix-loss".into(),
            "loss.w=0.25".into(),
            "ppo.norm_obs=false".into(),
            "seed=9".into(),
        ],
    )
    .unwrap();
    assert_eq!(cfg.loss.kind, jointppo::LossKind::MixLoss);
    assert_eq!(cfg.loss.w, 0.25);
    assert!(!cfg.ppo.norm_obs);
    assert_eq!(cfg.seed, 9);
    let (path, _) = err(BASE, &["no_equals_sign"]);
    assert_eq!(path, "no_equals_sign");
}

#[test]
fn agent_configs_without_an_env_need_their_spaces() {
    let doc = "total_timesteps = 100\nnum_envs = 1\nnum_steps = 64\n";
    let (path, _) = err(doc, &[]);
    assert_eq!(path, "obs_dim");
    let ok = format!("{doc}obs_dim = 3\n[action]\nkind = \"discrete\"\nheads = [2, 3]\n");
    Config::from_toml_with_overrides(&ok, &[]).unwrap();
    let (path, _) = err(
        &format!("{doc}obs_dim = 3\n[action]\nkind = \"discrete\"\nheads = [2, 0]\n"),
        &[],
    );
    assert_eq!(path, "action.heads[1]");
}

#[test]
fn a_network_that_cannot_give_the_actions_is_named() {
    let microrts = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/paper-microrts.toml"
    ))
    .unwrap();
    let gridnet = "network={ kind = \"gridnet\", obs_shape = [27, 10, 10] }";
    // The gridnet gives logits per cell: the space must ask for them, over the map's cells.
    let (path, reason) = err(&microrts, &[gridnet]);
    assert_eq!(path, "network.kind");
    assert!(reason.contains("per_entity_logits"), "{reason}");
    let (path, reason) = err(
        &microrts,
        &[
            gridnet,
            "action.per_entity_logits=true",
            "action.heads=[99, 6, 4, 4, 4, 4, 7, 49]",
        ],
    );
    assert_eq!(path, "network.kind");
    assert!(reason.contains("heads[0] = 100 cells"), "{reason}");
    let (path, _) = err(
        &microrts,
        &[
            "network={ kind = \"gridnet\", obs_shape = [27, 10, 10], channels = [] }",
            "action.per_entity_logits=true",
        ],
    );
    assert_eq!(path, "network.channels");
    // Blocks past what halves the map would only grow the decoder's map (2^blocks a side).
    let (path, reason) = err(
        &microrts,
        &[
            "network={ kind = \"gridnet\", obs_shape = [27, 10, 10], channels = [1, 1, 1, 1, 1, 1, 1, 1] }",
            "action.per_entity_logits=true",
        ],
    );
    assert_eq!(path, "network.channels");
    assert!(reason.contains("8 blocks decode a 10x10 map"), "{reason}");
    let (path, _) = err(
        &microrts,
        &[
            "action.autoregressive=false",
            "action.per_entity_logits=true",
        ],
    );
    assert_eq!(path, "action.per_entity_logits");
    let (path, reason) = err(
        BASE,
        &["network={ kind = \"gridnet\", obs_shape = [1, 2, 3] }"],
    );
    assert_eq!(path, "network.obs_shape", "{reason}");
    let ok = [gridnet, "action.per_entity_logits=true"].map(String::from);
    Config::from_toml_with_overrides(&microrts, &ok).unwrap();
}
