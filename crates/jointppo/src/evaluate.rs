//! Playing whole episodes with an agent, for evaluation: no experience is recorded.

use crate::agent::Agent;
use crate::envs::EnvBatch;
use crate::episodes::EpisodeTracker;
use crate::error::Result;

/// Plays until `episodes` episodes have ended across `envs` and returns their undiscounted
/// returns, in the order they ended. Greedy takes the most likely actions; otherwise actions
/// are sampled (the agent is switched out of training mode for this and back afterwards).
pub fn episode_returns(
    agent: &mut Agent,
    envs: &mut dyn EnvBatch,
    episodes: usize,
    greedy: bool,
) -> Result<Vec<f64>> {
    let was_training = agent.is_training();
    agent.set_training(false);
    let result = play(agent, envs, episodes, greedy);
    agent.set_training(was_training);
    result
}

fn play(
    agent: &mut Agent,
    envs: &mut dyn EnvBatch,
    episodes: usize,
    greedy: bool,
) -> Result<Vec<f64>> {
    let mut obs = envs.reset();
    let mut tracker = EpisodeTracker::new(envs.len());
    let mut returns = Vec::with_capacity(episodes);
    while returns.len() < episodes {
        let masks = envs.masks();
        let out = if greedy {
            agent.act_greedy(&obs, &masks)?
        } else {
            agent.act(&obs, &masks)?
        };
        let step = envs.step(&out.actions)?;
        let ended = tracker.step(&step.rewards, &step.terminated, &step.truncated);
        returns.extend(ended.iter().map(|e| e.ret));
        obs = step.obs;
    }
    returns.truncate(episodes);
    Ok(returns)
}
