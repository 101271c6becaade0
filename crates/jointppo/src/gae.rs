//! Generalised advantage estimation over a `[T, N]` rollout, with termination and time-limit
//! truncation told apart: a terminated step has no future value, a truncated one bootstraps from
//! the value of its final observation, and neither passes advantage back across the boundary.

/// One rollout, time-major `[T, N]` arrays.
pub struct Trajectory<'a> {
    /// Number of environments (`N`).
    pub n_envs: usize,
    /// `[T, N]` rewards.
    pub rewards: &'a [f32],
    /// `[T, N]` value estimates of the observations the steps were taken from.
    pub values: &'a [f32],
    /// `[T, N]`: the episode reached a terminal state (no bootstrap).
    pub terminated: &'a [bool],
    /// `[T, N]`: the time limit cut the episode (bootstrap from `truncated_values`).
    pub truncated: &'a [bool],
    /// Value of the final observation of each truncated step (ignored elsewhere).
    pub truncated_values: &'a [f32],
    /// `[N]` values of the observations after the last step.
    pub last_values: &'a [f32],
}

/// Returns `(advantages, returns)`, both `[T, N]`, with `returns = advantages + values`.
pub fn gae(t: &Trajectory, gamma: f32, lambda: f32) -> (Vec<f32>, Vec<f32>) {
    let n = t.n_envs;
    let steps = t.rewards.len() / n;
    let mut adv = vec![0.0f32; steps * n];
    for e in 0..n {
        let mut carry = 0.0f32;
        for s in (0..steps).rev() {
            let j = s * n + e;
            let next_value = if t.terminated[j] {
                0.0
            } else if t.truncated[j] {
                t.truncated_values[j]
            } else if s + 1 == steps {
                t.last_values[e]
            } else {
                t.values[j + n]
            };
            if t.terminated[j] || t.truncated[j] {
                carry = 0.0;
            }
            let delta = t.rewards[j] + gamma * next_value - t.values[j];
            carry = delta + gamma * lambda * carry;
            adv[j] = carry;
        }
    }
    let returns = adv.iter().zip(t.values).map(|(a, v)| a + v).collect();
    (adv, returns)
}
