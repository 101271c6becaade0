//! `jointppo rollout`: replay a given action sequence in a MuJoCo environment and write the
//! trajectory, so that an environment can be checked against Gymnasium (or anything else) by
//! feeding both the same actions.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use jointppo_mujoco::{EnvSpec, Options};
use serde_json::json;

#[derive(clap::Args)]
pub struct Args {
    /// Environment id: any of Gymnasium 1.2.2's MuJoCo ids in v4 or v5 (HalfCheetah, Hopper,
    /// Walker2d, Ant, Swimmer, Humanoid, InvertedPendulum, InvertedDoublePendulum, Reacher,
    /// HumanoidStandup; Pusher-v5), e.g. Reacher-v5.
    #[arg(long)]
    env: String,
    /// JSON file holding an array of actions, each an array of numbers (one per actuator).
    #[arg(long)]
    actions: PathBuf,
    /// Scale of the reset noise (default: the environment's, as in Gymnasium). 0 starts from
    /// the model's initial state (qpos0, zero velocities, targets where the model puts them)
    /// for every id, also those whose Gymnasium constructor has no reset_noise_scale.
    #[arg(long, allow_hyphen_values = true)]
    reset_noise_scale: Option<f64>,
    /// Seed of the reset noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Another constructor option under Gymnasium's name, e.g. --option frame_skip=2 or
    /// --option main_body=torso (value in JSON; anything else is a string).
    #[arg(long = "option", value_name = "KEY=VALUE")]
    options: Vec<String>,
    /// Directory of Gymnasium's MuJoCo XML models (default: $JOINTPPO_MUJOCO_MODELS, else the
    /// one scripts/setup filled).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Where to write {"obs", "reward", "terminated", "truncated"} as JSON.
    #[arg(long)]
    output: PathBuf,
}

/// Resets once, then applies every action in turn, on past the end of an episode as a plain
/// Gymnasium loop does (no reset); `obs` holds the reset observation and then one per action.
pub fn run(args: &Args) -> Result<()> {
    let spec = EnvSpec::new(&args.env, &options(args)?)?;
    let actions = read_actions(args)?;
    let mut env = spec.make(args.seed)?;
    let mut obs = vec![env.reset_f64()];
    let (mut reward, mut terminated, mut truncated) = (Vec::new(), Vec::new(), Vec::new());
    for (i, action) in actions.iter().enumerate() {
        let step = env
            .try_step(action)
            .map_err(anyhow::Error::from)
            .and_then(|step| {
                finite("the reward", &[step.reward])?;
                finite("an observation", &step.obs)?;
                Ok(step)
            })
            .with_context(|| format!("action {i} of {}", args.actions.display()))?;
        obs.push(step.obs);
        reward.push(step.reward);
        terminated.push(step.terminated);
        truncated.push(step.truncated);
    }
    let trajectory = json!({
        "obs": obs, "reward": reward, "terminated": terminated, "truncated": truncated,
    });
    std::fs::write(&args.output, format!("{trajectory}\n"))
        .with_context(|| format!("cannot write {}", args.output.display()))
}

/// Refuses a value that is not finite, which JSON would write as null: the result of an
/// action too large for the environment (its control cost or its physics).
fn finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().find(|x| !x.is_finite()) {
        Some(x) => bail!("{what} is {x}: the action is too large for the environment"),
        None => Ok(()),
    }
}

fn options(args: &Args) -> Result<Options> {
    let mut fields = serde_json::Map::new();
    for option in &args.options {
        let Some((key, value)) = option.split_once('=') else {
            bail!("--option {option}: expected KEY=VALUE");
        };
        let value = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        fields.insert(key.to_string(), value);
    }
    let mut options: Options = serde_json::from_value(fields.into())
        .context("--option: not an option of the MuJoCo environments")?;
    if args.reset_noise_scale.is_some() {
        options.reset_noise_scale = args.reset_noise_scale;
    }
    if args.models.is_some() {
        options.models_dir.clone_from(&args.models);
    }
    Ok(options)
}

fn read_actions(args: &Args) -> Result<Vec<Vec<f64>>> {
    let path = &args.actions;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the actions file {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: expected a JSON array of actions, each an array of finite numbers",
            path.display()
        )
    })
}
