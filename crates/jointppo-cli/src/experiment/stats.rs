//! Intervals and aggregates over seeds and tasks, after rliable (Agarwal et al. 2021, "Deep RL
//! at the Edge of the Statistical Precipice"): the percentile bootstrap, the interquartile mean,
//! the stratified bootstrap over tasks and performance profiles. The resampling is seeded, so a
//! report redrawn from the same runs shows the same intervals.

use jointppo_policy::rng::Rng;

/// Resamples behind each interval (rliable's default for its performance profiles).
const REPS: usize = 2000;
/// Every interval starts from this seed: a cell's interval does not depend on the cells drawn
/// before it.
const SEED: u64 = 0xB007_57A7;

pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// The `q`-th percentile (0..=100) of sorted values, linear between order statistics (numpy's
/// default, which rliable's intervals use).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q / 100.0;
    let i = h.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (h - i as f64) * (sorted[j] - sorted[i])
}

/// The interquartile mean: rliable's `aggregate_iqm`, `scipy.stats.trim_mean(x, 0.25)`, which
/// drops `floor(n / 4)` values from each end and averages the rest (all of them below 4).
pub fn iqm(x: &[f64]) -> f64 {
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    mean(&sorted[cut..sorted.len() - cut])
}

/// The fraction of scores above `tau`: one point of rliable's run-score performance profile.
pub fn fraction_above(x: &[f64], tau: f64) -> f64 {
    x.iter().filter(|&&v| v > tau).count() as f64 / x.len() as f64
}

/// The 95% percentile-bootstrap interval of `statistic`, computed on all strata together, with
/// each stratum resampled with replacement on its own: one stratum is the ordinary bootstrap
/// over seeds; one stratum per task is rliable's stratified bootstrap, which keeps every task's
/// share of the runs. `None` when no stratum has two values to resample.
pub fn interval(strata: &[&[f64]], statistic: &dyn Fn(&[f64]) -> f64) -> Option<(f64, f64)> {
    if strata.iter().all(|s| s.len() < 2) {
        return None;
    }
    let mut rng = Rng::new(SEED);
    let mut sample = Vec::with_capacity(strata.iter().map(|s| s.len()).sum());
    let mut stats: Vec<f64> = (0..REPS)
        .map(|_| {
            sample.clear();
            for stratum in strata {
                sample.extend((0..stratum.len()).map(|_| stratum[rng.below(stratum.len())]));
            }
            statistic(&sample)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    Some((percentile(&stats, 2.5), percentile(&stats, 97.5)))
}

/// The bootstrap interval of the mean of one sample (seeds of a cell).
pub fn mean_interval(x: &[f64]) -> Option<(f64, f64)> {
    interval(&[x], &mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_iqm_trims_a_quarter_from_each_end_as_scipy_does() {
        // [1..8]: 2 cut from each end, mean of 3, 4, 5, 6.
        assert_eq!(iqm(&[1., 2., 3., 4., 5., 6., 7., 8.]), 4.5);
        // 5 values: floor(1.25) = 1 cut from each end, mean of 2, 3, 4.
        assert_eq!(iqm(&[1., 2., 3., 4., 100.]), 3.0);
        // 7 unsorted values: 0 and 100 go, mean of 1..=5.
        assert_eq!(iqm(&[5., 1., 4., 2., 3., 100., 0.]), 3.0);
        // 6 values: 1 from each end, mean of 2, 3, 4, 5.
        assert_eq!(iqm(&[1., 2., 3., 4., 5., 60.]), 3.5);
        // Below 4 values nothing is cut.
        assert_eq!(iqm(&[1., 2., 6.]), 3.0);
    }

    #[test]
    fn percentiles_interpolate_between_order_statistics() {
        // (4 - 1) * 0.025 = 0.075 of the way from 1 to 2; 2.925 from 1 to 4.
        assert!((percentile(&[1., 2., 3., 4.], 2.5) - 1.075).abs() < 1e-12);
        assert!((percentile(&[1., 2., 3., 4.], 97.5) - 3.925).abs() < 1e-12);
        assert_eq!(percentile(&[7.], 50.0), 7.0);
    }

    #[test]
    fn the_bootstrap_interval_of_two_values_spans_them() {
        // Resampled means of [0, 1] are 0, 1/2, 1 with chances 1/4, 1/2, 1/4: both ends are
        // far more likely than 2.5%.
        assert_eq!(mean_interval(&[0.0, 1.0]), Some((0.0, 1.0)));
        assert_eq!(mean_interval(&[3.0, 3.0, 3.0]), Some((3.0, 3.0)));
        assert_eq!(mean_interval(&[3.0]), None);
    }

    #[test]
    fn the_bootstrap_interval_matches_the_enumerated_bootstrap() {
        // All 5^5 resamples of five values, equally likely: their means' percentiles are the
        // interval the random bootstrap estimates.
        let x = [1.0, 2.0, 4.0, 8.0, 16.0];
        let mut all = Vec::new();
        for code in 0..5usize.pow(5) {
            let pick = |k: u32| x[code / 5usize.pow(k) % 5];
            all.push((0..5).map(pick).sum::<f64>() / 5.0);
        }
        all.sort_by(f64::total_cmp);
        let (lo, hi) = mean_interval(&x).unwrap();
        assert!((lo - percentile(&all, 2.5)).abs() < 0.25, "{lo}");
        assert!((hi - percentile(&all, 97.5)).abs() < 0.25, "{hi}");
        assert_eq!(mean_interval(&x), Some((lo, hi)), "seeded");
    }

    #[test]
    fn the_stratified_bootstrap_keeps_each_tasks_share() {
        // Two tasks whose runs agree within the task: every stratified resample is the same,
        // where pooling the four runs would move the mean between 0 and 1.
        let (a, b) = ([0.0, 0.0], [1.0, 1.0]);
        assert_eq!(interval(&[&a[..], &b[..]], &mean), Some((0.5, 0.5)));
        let (lo, hi) = mean_interval(&[0.0, 0.0, 1.0, 1.0]).unwrap();
        assert!(lo < 0.5 && hi > 0.5);
        // The IQM of two tasks' runs, each task resampled alone, stays inside their range.
        let (lo, hi) = interval(&[&[0.1, 0.2, 0.3][..], &[0.6, 0.8, 0.9][..]], &iqm).unwrap();
        assert!(0.1 <= lo && lo < hi && hi <= 0.9, "{lo} {hi}");
    }

    #[test]
    fn a_profile_counts_scores_strictly_above_tau() {
        let x = [0.1, 0.5, 0.9, 0.9];
        assert_eq!(fraction_above(&x, 0.0), 1.0);
        assert_eq!(fraction_above(&x, 0.5), 0.5);
        assert_eq!(fraction_above(&x, 0.9), 0.0);
    }
}
