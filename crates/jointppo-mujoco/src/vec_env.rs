//! [`VecEnv`]: `N` MuJoCo environments stepped in lockstep across threads, with Gymnasium's
//! auto-reset convention and the learner's action clipping.
//!
//! Long-lived workers wait between steps: they spin for [`SPIN`] first, which covers the
//! learner acting between two steps, and only then sleep, since waking a sleeping thread costs
//! about what one environment step does. A step starts by bumping a generation counter (and
//! waking the sleepers, if any), and then the calling thread and the workers claim environments
//! one at a time from a shared counter until none is left, so a worker that the scheduler runs
//! late (a busy machine) only means that the others step more of the environments; a step
//! never waits for a waiting thread, only for an environment already being stepped. Each
//! environment has its own random stream and physics, so the results do not depend on which
//! thread stepped it, nor on the number of threads.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use jointppo::envs::VecStep;
use jointppo::ActionSpace;
use jointppo_policy::rng::Rng;

use crate::error::{Error, Result};
use crate::mujoco_env::{to_f32, MujocoEnv, StepF64};
use crate::options::Options;
use crate::spec::EnvSpec;

/// `N` environments of one id. Observations are not normalised nor rewards scaled here: the
/// [`jointppo::Agent`] does both (with clip 10) and keeps their statistics in its checkpoints.
pub struct VecEnv {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    obs_dim: usize,
    /// Each action element's `[low, high]`.
    bounds: Vec<[f32; 2]>,
}

/// What the stepping threads share.
struct Shared {
    slots: Vec<Mutex<Slot>>,
    /// The next slot to step in the current step (at or past the end: none left).
    next: AtomicUsize,
    /// Slots stepped in the current step.
    done: AtomicUsize,
    /// A step panicked (a bug); the vector is unusable after it.
    panicked: AtomicBool,
    /// Bumped when a step starts.
    generation: AtomicU64,
    /// Set when the vector is dropped: the workers end.
    stop: AtomicBool,
    /// Workers asleep on `wake` (under `sleep`), which a step then has to wake.
    sleeping: AtomicUsize,
    sleep: Mutex<()>,
    wake: Condvar,
}

/// How long a worker spins for the next step before it sleeps.
const SPIN: Duration = Duration::from_micros(200);

/// One environment with the action it is to take and what its last step gave.
struct Slot {
    env: MujocoEnv,
    action: Vec<f64>,
    step: Option<Result<AutoResetStep>>,
}

/// A step, followed by a reset where the episode ended.
struct AutoResetStep {
    step: StepF64,
    /// The new episode's first observation, where the step ended one.
    reset_obs: Option<Vec<f64>>,
}

impl VecEnv {
    /// `n` environments `id` with `options`, on as many threads as there are cores (at most `n`).
    pub fn new(id: &str, options: &Options, n: usize, seed: u64) -> Result<Self> {
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        Self::from_spec(&EnvSpec::new(id, options)?, n, seed, cores)
    }

    /// `n` environments of `spec` on `threads` threads (the calling one included; clamped to
    /// `1..=n`). Environment `i` draws its reset noise from the `i`-th stream forked from
    /// `seed`, as the core's `VecEnv` seeds its environments.
    pub fn from_spec(spec: &EnvSpec, n: usize, seed: u64, threads: usize) -> Result<Self> {
        if n == 0 {
            return Err(Error::arg("n", "a vectorised environment needs at least 1"));
        }
        let mut rng = Rng::new(seed);
        let slots = (0..n)
            .map(|i| {
                let env = spec.make(rng.fork(i as u64).next_u64())?;
                Ok(Mutex::new(Slot {
                    action: vec![0.0; env.action_dim()],
                    env,
                    step: None,
                }))
            })
            .collect::<Result<Vec<_>>>()?;
        let shared = Arc::new(Shared {
            slots,
            next: AtomicUsize::new(n),
            done: AtomicUsize::new(n),
            panicked: AtomicBool::new(false),
            generation: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            sleeping: AtomicUsize::new(0),
            sleep: Mutex::new(()),
            wake: Condvar::new(),
        });
        let workers = (1..threads.clamp(1, n))
            .map(|_| {
                let shared = Arc::clone(&shared);
                std::thread::spawn(move || {
                    let mut seen = 0;
                    while let Some(generation) = shared.next_step(seen) {
                        seen = generation;
                        shared.work();
                    }
                })
            })
            .collect();
        Ok(VecEnv {
            shared,
            workers,
            obs_dim: spec.obs_dim(),
            bounds: spec.action_bounds(),
        })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.shared.slots.len()
    }

    /// True when there are no environments.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of threads stepping the environments (the calling one included).
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Length of one environment's observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The action space: continuous, one dimension per actuator.
    pub fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            dim: self.bounds.len(),
        }
    }

    /// Each action element's `[low, high]`, which [`VecEnv::step`] clips to.
    pub fn action_bounds(&self) -> &[[f32; 2]] {
        &self.bounds
    }

    /// Continuous actions have no masks.
    pub fn masks(&self) -> Vec<bool> {
        Vec::new()
    }

    /// Starts an episode in every environment; row-major `[n, obs_dim]` observations.
    pub fn reset(&mut self) -> Vec<f32> {
        (0..self.len())
            .flat_map(|i| to_f32(&self.shared.slot(i).env.reset_f64()))
            .collect()
    }

    /// Steps every environment with its row of `actions` (row-major `[n, action_dim]`, each
    /// element clipped to its bounds first). An environment whose episode ended is reset at
    /// once: its row of `obs` is the new episode's first observation and its row of
    /// `final_obs` the ended episode's last (zeros where none ended), as Gymnasium's
    /// vector environments report it.
    pub fn step(&mut self, actions: &[f32]) -> Result<VecStep> {
        let dim = self.bounds.len();
        if actions.len() != self.len() * dim {
            return Err(Error::arg(
                "actions",
                format!(
                    "has {} elements, expected {} ({} environments x {dim})",
                    actions.len(),
                    self.len() * dim,
                    self.len()
                ),
            ));
        }
        if let Some(i) = actions.iter().position(|a| !a.is_finite()) {
            return Err(Error::arg(
                "actions",
                format!(
                    "element {} of environment {} is {} (actions must be finite)",
                    i % dim,
                    i / dim,
                    actions[i]
                ),
            ));
        }
        for (i, row) in actions.chunks_exact(dim).enumerate() {
            let mut slot = self.shared.slot(i);
            for ((a, &x), &[low, high]) in slot.action.iter_mut().zip(row).zip(&self.bounds) {
                *a = x.clamp(low, high) as f64;
            }
        }
        self.shared.done.store(0, Ordering::SeqCst);
        self.shared.next.store(0, Ordering::SeqCst);
        self.shared.generation.fetch_add(1, Ordering::SeqCst);
        self.shared.wake_sleepers();
        self.shared.work();
        self.shared.wait();
        let mut out = VecStep {
            final_obs: vec![0.0; self.len() * self.obs_dim],
            ..VecStep::default()
        };
        for i in 0..self.len() {
            let AutoResetStep { step, reset_obs } = self
                .shared
                .slot(i)
                .step
                .take()
                .expect("every slot is stepped")?;
            match reset_obs {
                Some(reset_obs) => {
                    out.final_obs[i * self.obs_dim..(i + 1) * self.obs_dim]
                        .copy_from_slice(&to_f32(&step.obs));
                    out.obs.extend(to_f32(&reset_obs));
                }
                None => out.obs.extend(to_f32(&step.obs)),
            }
            out.rewards.push(step.reward as f32);
            out.terminated.push(step.terminated);
            out.truncated.push(step.truncated);
        }
        Ok(out)
    }

    /// The states of all environments, for checkpoints.
    pub fn state(&self) -> serde_json::Value {
        (0..self.len())
            .map(|i| self.shared.slot(i).env.state())
            .collect()
    }

    /// Restores the states saved by [`VecEnv::state`].
    pub fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        let states = state
            .as_array()
            .filter(|s| s.len() == self.len())
            .ok_or_else(|| Error::State(format!("expected an array of {} states", self.len())))?;
        for (i, state) in states.iter().enumerate() {
            self.shared.slot(i).env.restore(state)?;
        }
        Ok(())
    }
}

impl Drop for VecEnv {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.wake_sleepers();
        for worker in self.workers.drain(..) {
            let _ = worker.join();
        }
    }
}

/// A step only panics by a bug; its message went to stderr through the panic hook.
const STEP_PANICKED: &str = "an environment step panicked on a stepping thread (see above)";

impl Shared {
    /// Slot `i`. Its lock is only ever held briefly and never across another lock.
    fn slot(&self, i: usize) -> MutexGuard<'_, Slot> {
        self.slots[i]
            .lock()
            .unwrap_or_else(|_| panic!("{STEP_PANICKED}"))
    }

    /// Waits, spinning for [`SPIN`] and then asleep, until a step after generation `seen`
    /// starts, and returns its generation; `None` once the vector is dropped.
    fn next_step(&self, seen: u64) -> Option<u64> {
        let spin_until = Instant::now() + SPIN;
        loop {
            if self.stop.load(Ordering::SeqCst) {
                return None;
            }
            let generation = self.generation.load(Ordering::SeqCst);
            if generation != seen {
                return Some(generation);
            }
            if Instant::now() >= spin_until {
                break;
            }
            std::hint::spin_loop();
        }
        let mut guard = self.sleep.lock().unwrap_or_else(|e| e.into_inner());
        // Counted before the generation is read again, so a step that starts after this
        // read sees the sleeper and wakes it (under the lock this thread holds until it waits).
        self.sleeping.fetch_add(1, Ordering::SeqCst);
        let next = loop {
            if self.stop.load(Ordering::SeqCst) {
                break None;
            }
            let generation = self.generation.load(Ordering::SeqCst);
            if generation != seen {
                break Some(generation);
            }
            guard = self.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
        };
        self.sleeping.fetch_sub(1, Ordering::SeqCst);
        next
    }

    /// Wakes the workers asleep in [`Shared::next_step`], if any.
    fn wake_sleepers(&self) {
        if self.sleeping.load(Ordering::SeqCst) > 0 {
            let _guard = self.sleep.lock().unwrap_or_else(|e| e.into_inner());
            self.wake.notify_all();
        }
    }

    /// Steps slots until none is left unclaimed in the current step.
    fn work(&self) {
        loop {
            let i = self.next.fetch_add(1, Ordering::SeqCst);
            if i >= self.slots.len() {
                return;
            }
            if catch_unwind(AssertUnwindSafe(|| self.slot(i).step())).is_err() {
                self.panicked.store(true, Ordering::SeqCst);
            }
            self.done.fetch_add(1, Ordering::SeqCst);
        }
    }

    /// Waits for the slots other threads are stepping (at most one environment step each).
    fn wait(&self) {
        while self.done.load(Ordering::SeqCst) < self.slots.len() {
            std::thread::yield_now();
        }
        if self.panicked.load(Ordering::SeqCst) {
            panic!("{STEP_PANICKED}");
        }
    }
}

impl Slot {
    fn step(&mut self) {
        let result = self.env.try_step(&self.action).map(|step| {
            let ended = step.terminated || step.truncated;
            AutoResetStep {
                reset_obs: ended.then(|| self.env.reset_f64()),
                step,
            }
        });
        self.step = Some(result);
    }
}
