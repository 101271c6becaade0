//! Behaviour cloning: the actor trained on another player's actions (a scripted bot's, a
//! stronger agent's) with the per-head cross-entropy on the same action heads PPO trains, as a
//! cheap bootstrap before PPO (RAISocketAI, the 2023 microRTS winner, found it so). Discrete
//! action spaces; the critic is left as it is.

use tch::Kind;

use super::Agent;
use crate::error::{check_len, Error, Result};
use crate::torch::tensors::{bool_2d, tensor_2d};
use jointppo_policy::distributions::given_sample;
use jointppo_policy::space::ActionSpace;

impl Agent {
    /// Trains the actor to choose `actions` (`[rows, n_sub]`, whole numbers, each legal under
    /// its row of `masks`, `[rows, mask_len]`; a head that takes no part may hold anything) on
    /// raw observations `obs` (`[rows, obs_dim]`, normalised with the agent's statistics, which
    /// this does not change): `epochs` passes of shuffled minibatches of `minibatch` rows, each
    /// an Adam step on the mean over rows of `-sum_i log pi(a_i | s)` over the active heads, at
    /// the config's learning rate and gradient clip. Returns that loss over all rows after the
    /// last step. Between rollouts only (PPO's ratios need the rollout's policy), and refused,
    /// with nothing changed, for continuous actions, illegal choices or bad lengths.
    pub fn imitate(
        &mut self,
        obs: &[f32],
        masks: &[bool],
        actions: &[f32],
        epochs: usize,
        minibatch: usize,
    ) -> Result<f32> {
        let ActionSpace::Discrete(space) = &self.space else {
            return Err(Error::arg(
                "actions",
                "behaviour cloning is for discrete actions (this agent's are continuous)",
            ));
        };
        if self.holds_rollout() {
            return Err(Error::State(
                "imitate between rollouts: this agent holds steps of an unfinished rollout (call it right after an update, or before the first act)".into(),
            ));
        }
        if epochs == 0 || minibatch == 0 {
            return Err(Error::arg(
                "epochs",
                "epochs and minibatch must be at least 1",
            ));
        }
        let rows = self.rows_of(obs, masks)?;
        let k = space.heads.len();
        check_len("actions", actions, rows * k)?;
        let given = given_sample(space, masks, actions)?;
        let obs = self.normalised(obs);
        let lr = self.cfg.ppo.learning_rate;
        let max_norm = match self.cfg.ppo.max_grad_norm {
            n if n > 0.0 => n,
            _ => f64::INFINITY,
        };
        let n_logits = space.n_logits();
        let chosen: Vec<f32> = given.actions.iter().map(|&a| a as f32).collect();
        // One minibatch's rows, as the tensors evaluate takes.
        let loss_of = |agent: &Agent, rows: &[usize]| {
            let active = bool_2d(&gather(&given.active, k, rows), k).to_kind(Kind::Float);
            let (logp, _, _) = agent.policy.evaluate(
                &tensor_2d(&gather(&obs, agent.obs_dim, rows), agent.obs_dim),
                &tensor_2d(&gather(&chosen, k, rows), k),
                Some(&bool_2d(
                    &gather(&given.head_masks, n_logits, rows),
                    n_logits,
                )),
                &active,
            );
            -(logp * active).sum(Kind::Float) / rows.len() as f64
        };
        let before = (self.adam.snapshot(), self.rng.clone());
        let mut order: Vec<usize> = (0..rows).collect();
        for _ in 0..epochs {
            self.rng.shuffle(&mut order);
            for chunk in order.chunks(minibatch) {
                let loss = loss_of(self, chunk);
                self.adam.zero_grad();
                loss.backward();
                if let Err(norm) = self.adam.clipped_step(lr, max_norm) {
                    self.adam.restore(&before.0);
                    self.rng = before.1;
                    self.policy.weights_changed();
                    return Err(Error::State(format!(
                        "behaviour cloning cannot proceed: the gradient norm is {norm} (not finite); the agent is as it was"
                    )));
                }
            }
        }
        self.policy.weights_changed();
        let _guard = tch::no_grad_guard();
        let all: Vec<usize> = (0..rows).collect();
        Ok(loss_of(self, &all).double_value(&[]) as f32)
    }
}

/// The rows `rows` of row-major `data` whose rows are `width` long, one after another.
fn gather<T: Copy>(data: &[T], width: usize, rows: &[usize]) -> Vec<T> {
    rows.iter()
        .flat_map(|&r| data[r * width..(r + 1) * width].iter().copied())
        .collect()
}
