//! A run's budget: `total_timesteps`, and with `minutes` a limit on training wall time too.
//! The run ends at whichever comes first, and the schedules (the learning-rate anneal, `w`)
//! follow whichever is nearer its end, so that an annealed run reaches lr 0 where it stops,
//! as one with a step budget alone does.

use std::time::Instant;

use crate::config::Config;

/// Training wall time across the sessions of a run: this session's, since the agent was built
/// or loaded, plus what the earlier ones spent (kept in the agent's checkpoints).
#[derive(Clone, Debug)]
pub struct Clock {
    started: Instant,
    earlier_s: f64,
}

impl Clock {
    /// A clock that has already counted `earlier_s` seconds.
    pub fn resumed(earlier_s: f64) -> Self {
        Clock {
            started: Instant::now(),
            earlier_s,
        }
    }

    /// Seconds of wall time: the earlier ones plus those since the clock started.
    pub fn seconds(&self) -> f64 {
        self.earlier_s + self.started.elapsed().as_secs_f64()
    }
}

/// The fraction of `cfg`'s time budget that `seconds` of training use, at most 1; 0 without
/// a budget.
pub fn time_used(cfg: &Config, seconds: f64) -> f64 {
    match cfg.minutes {
        Some(minutes) => (seconds / (minutes * 60.0)).min(1.0),
        None => 0.0,
    }
}

/// The schedules' position after `updates` of a run of `num_updates` by steps: `(anneal, w)`,
/// the fraction of the budget used as the learning-rate anneal counts it (`updates /
/// num_updates`) and as `w`'s schedule does (1 at the last update), each the larger of the
/// step and the time fractions.
pub fn progress(updates: u64, num_updates: u64, time_used: f64) -> (f64, f64) {
    let anneal = updates as f64 / num_updates as f64;
    let w = updates as f64 / num_updates.saturating_sub(1).max(1) as f64;
    (anneal.max(time_used), w.max(time_used))
}

#[cfg(test)]
mod tests {
    use super::progress;

    #[test]
    fn the_schedules_follow_the_budget_nearer_its_end() {
        // Steps alone: the anneal counts updates of the run, `w` reaches 1 at the last one.
        assert_eq!(progress(0, 10, 0.0), (0.0, 0.0));
        assert_eq!(progress(9, 10, 0.0), (0.9, 1.0));
        // Time further along than steps takes over, and the other way round.
        assert_eq!(progress(2, 10, 0.75), (0.75, 0.75));
        assert_eq!(progress(8, 10, 0.5), (0.8, 8.0 / 9.0));
    }
}
