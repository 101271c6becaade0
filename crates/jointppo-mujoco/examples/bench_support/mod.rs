//! What the benchmark examples share: CPU-time clocks (other programs on a shared machine then
//! count against neither side of a comparison) and uniform random actions.

use jointppo_policy::rng::Rng;

/// Seconds of CPU time this thread has used.
pub fn thread_cpu_seconds() -> f64 {
    cpu_seconds(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// Seconds of CPU time on `clock` (a thread's or the process's CPU-time clock).
pub fn cpu_seconds(clock: libc::clockid_t) -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into `ts`, which is valid for writes.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// `n` actions uniform in the bounds, row-major.
pub fn random_actions(bounds: &[[f32; 2]], n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    (0..n)
        .flat_map(|_| {
            bounds
                .iter()
                .map(|&[lo, hi]| [lo as f64, hi as f64])
                .collect::<Vec<_>>()
        })
        .map(|[lo, hi]| lo + (hi - lo) * rng.uniform())
        .collect()
}
