//! Two-sample tests behind "loss A scores differently from loss B": Mann-Whitney U (ranks only,
//! exact for small samples without ties) and Welch's t (means, unequal variances), both
//! two-sided, with the p values scipy.stats gives (`mannwhitneyu`, `ttest_ind(equal_var=False)`).

use super::stats::mean;

/// Both samples at most this long and no ties: the exact distribution of U is enumerated.
const EXACT_UP_TO: usize = 10;

/// The outcome of a Mann-Whitney U test.
#[derive(Debug, PartialEq)]
pub struct MannWhitney {
    pub p: f64,
    /// From the exact distribution of U, not the normal approximation.
    pub exact: bool,
}

/// Mann-Whitney U of `x` against `y`; `None` when either is empty.
pub fn mann_whitney(x: &[f64], y: &[f64]) -> Option<MannWhitney> {
    let (n, m) = (x.len(), y.len());
    if n == 0 || m == 0 {
        return None;
    }
    let u_x: f64 = x
        .iter()
        .flat_map(|a| y.iter().map(move |b| (a, b)))
        .map(|(a, b)| match a.total_cmp(b) {
            std::cmp::Ordering::Greater => 1.0,
            std::cmp::Ordering::Equal => 0.5,
            std::cmp::Ordering::Less => 0.0,
        })
        .sum();
    let u = u_x.max((n * m) as f64 - u_x);
    let mut pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    pooled.sort_by(f64::total_cmp);
    let ties: Vec<f64> = pooled
        .chunk_by(|a, b| a == b)
        .map(|group| group.len() as f64)
        .filter(|&t| t > 1.0)
        .collect();
    if ties.is_empty() && n <= EXACT_UP_TO && m <= EXACT_UP_TO {
        let counts = u_counts(n, m);
        let total: f64 = counts.iter().sum();
        let at_least: f64 = counts[u as usize..].iter().sum();
        return Some(MannWhitney {
            p: (2.0 * at_least / total).min(1.0),
            exact: true,
        });
    }
    // The normal approximation with scipy's tie correction and continuity correction.
    let total = (n + m) as f64;
    let tie_term: f64 = ties.iter().map(|t| t * t * t - t).sum();
    let sd = ((n * m) as f64 / 12.0 * ((total + 1.0) - tie_term / (total * (total - 1.0)))).sqrt();
    let p = if sd > 0.0 {
        let z = (u - (n * m) as f64 / 2.0 - 0.5) / sd;
        erfc(z / std::f64::consts::SQRT_2).min(1.0)
    } else {
        1.0
    };
    Some(MannWhitney { p, exact: false })
}

/// How many of the orderings of `n` and `m` values give each U (0..=n*m): an ordering ends in
/// an x, which beats all m y's, or in a y, which beats nothing, hence
/// `c(n, m; u) = c(n - 1, m; u - m) + c(n, m - 1; u)`.
fn u_counts(n: usize, m: usize) -> Vec<f64> {
    // counts[i][j]: the distribution for i x's and j y's.
    let mut counts: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); m + 1]; n + 1];
    for i in 0..=n {
        for j in 0..=m {
            counts[i][j] = if i == 0 || j == 0 {
                vec![1.0]
            } else {
                (0..=i * j)
                    .map(|u| {
                        let last_x = u
                            .checked_sub(j)
                            .and_then(|v| counts[i - 1][j].get(v))
                            .unwrap_or(&0.0);
                        last_x + counts[i][j - 1].get(u).unwrap_or(&0.0)
                    })
                    .collect()
            };
        }
    }
    counts.swap_remove(n).swap_remove(m)
}

/// Welch's t test of `x` against `y`, its two-sided p value; `None` with fewer than two values
/// on a side or no variance on either.
pub fn welch(x: &[f64], y: &[f64]) -> Option<f64> {
    let var = |v: &[f64]| {
        let m = mean(v);
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64
    };
    if x.len() < 2 || y.len() < 2 {
        return None;
    }
    let (a, b) = (var(x) / x.len() as f64, var(y) / y.len() as f64);
    if a + b == 0.0 {
        return None;
    }
    let t = (mean(x) - mean(y)) / (a + b).sqrt();
    // Welch-Satterthwaite degrees of freedom.
    let df = (a + b).powi(2) / (a * a / (x.len() - 1) as f64 + b * b / (y.len() - 1) as f64);
    Some(student_two_sided(t, df))
}

/// P(|T| >= |t|) for Student's t with `df` degrees of freedom: `I_{df/(df+t^2)}(df/2, 1/2)`.
fn student_two_sided(t: f64, df: f64) -> f64 {
    regularized_beta(df / 2.0, 0.5, df / (df + t * t))
}

/// The regularized incomplete beta function `I_x(a, b)`, from its continued fraction, which
/// converges fast for `x < (a + 1) / (a + b + 2)`; beyond that, by `I_x(a, b) = 1 - I_{1-x}(b, a)`.
fn regularized_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// The continued fraction of the incomplete beta function, evaluated by the modified Lentz
/// method: `1 / (1 + d1 / (1 + d2 / (1 + ...)))` with `d_{2k+1} = -(a+k)(a+b+k)x / ((a+2k)(a+2k+1))`
/// and `d_{2k} = k(b-k)x / ((a+2k-1)(a+2k))`.
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const FLOOR: f64 = 1e-300;
    let nonzero = |v: f64| if v.abs() < FLOOR { FLOOR } else { v };
    // One step of Lentz's recurrence: the new numerator and denominator ratios.
    let step = |d: f64, c: f64, coefficient: f64| {
        (
            1.0 / nonzero(1.0 + coefficient * d),
            nonzero(1.0 + coefficient / c),
        )
    };
    let mut c = 1.0;
    let mut d = 1.0 / nonzero(1.0 - (a + b) * x / (a + 1.0));
    let mut value = d;
    for k in 1..=500 {
        let k = k as f64;
        let even = k * (b - k) * x / ((a + 2.0 * k - 1.0) * (a + 2.0 * k));
        (d, c) = step(d, c, even);
        value *= d * c;
        let odd = -(a + k) * (a + b + k) * x / ((a + 2.0 * k) * (a + 2.0 * k + 1.0));
        (d, c) = step(d, c, odd);
        value *= d * c;
        if (d * c - 1.0).abs() < 1e-15 {
            break;
        }
    }
    value
}

/// `ln Γ(x)` for `x >= 1/2` (Lanczos, g = 7, nine terms; about 15 digits).
fn ln_gamma(x: f64) -> f64 {
    const LANCZOS: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let x = x - 1.0;
    let sum = LANCZOS[1..]
        .iter()
        .enumerate()
        .fold(LANCZOS[0], |s, (i, c)| s + c / (x + i as f64 + 1.0));
    let t = x + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The complementary error function (a Chebyshev fit, relative error below 1.2e-7: ample for
/// p values printed to three digits).
fn erfc(x: f64) -> f64 {
    const FIT: [f64; 10] = [
        -1.265_512_23,
        1.000_023_68,
        0.374_091_96,
        0.096_784_18,
        -0.186_288_06,
        0.278_868_07,
        -1.135_203_98,
        1.488_515_87,
        -0.822_152_23,
        0.170_872_77,
    ];
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = FIT.iter().rev().fold(0.0, |acc, c| c + t * acc);
    let r = t * (-z * z + poly).exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn mann_whitney_is_exact_for_small_samples_without_ties() {
        // U = 9 of 9: one ordering in C(6, 3) = 20 is as extreme each way, p = 2/20.
        let p = mann_whitney(&[1., 2., 3.], &[4., 5., 6.]).unwrap();
        assert!(p.exact && close(p.p, 0.1, 1e-12), "{p:?}");
        // C(4, 2) = 6 orderings: p = 2/6.
        let p = mann_whitney(&[1., 2.], &[3., 4.]).unwrap();
        assert!(close(p.p, 1.0 / 3.0, 1e-12), "{p:?}");
        // x beats y twice: U <= 2 in 1 + 1 + 2 = 4 of C(11, 5) = 462 orderings, p = 8/462
        // (scipy: 0.017316017316017316).
        let p = mann_whitney(&[2.0, 4.1, 1.5, 3.3, 5.2], &[6.1, 3.9, 7.4, 8.0, 5.5, 9.9]);
        assert!(close(p.unwrap().p, 8.0 / 462.0, 1e-12));
        // The same samples either way round.
        assert_eq!(
            mann_whitney(&[4., 5., 6.], &[1., 2., 3.]),
            mann_whitney(&[1., 2., 3.], &[4., 5., 6.])
        );
        assert_eq!(u_counts(2, 2), vec![1., 1., 2., 1., 1.]);
    }

    #[test]
    fn mann_whitney_with_ties_uses_the_corrected_normal_approximation() {
        // U = 22.5 of 25, mean 12.5; one pair of tied 3s: sd = sqrt(25/12 (11 - 6/90)) =
        // 4.77261; z = (22.5 - 12.5 - 0.5) / sd = 1.99053; p = erfc(z / sqrt 2) = 0.046533
        // (scipy: 0.046532985074510584).
        let p = mann_whitney(&[1., 2., 3., 4., 5.], &[3., 6., 7., 8., 9.]).unwrap();
        assert!(!p.exact && close(p.p, 0.046_532_985, 1e-6), "{p:?}");
        // All equal: no evidence either way.
        assert_eq!(mann_whitney(&[1., 1.], &[1., 1.]).unwrap().p, 1.0);
    }

    #[test]
    fn students_t_matches_its_closed_forms() {
        // One degree of freedom is the Cauchy distribution: P(|T| >= 1) = 1/2.
        assert!(close(student_two_sided(1.0, 1.0), 0.5, 1e-10));
        // Two: P(|T| >= t) = 1 - t / sqrt(2 + t^2), 0.183503 at t = 2.
        assert!(close(
            student_two_sided(2.0, 2.0),
            1.0 - 2.0 / 6f64.sqrt(),
            1e-10
        ));
        assert!(close(student_two_sided(0.0, 5.0), 1.0, 1e-12));
        // Γ(5) = 24, Γ(1/2) = sqrt(pi).
        assert!(close(ln_gamma(5.0), 24f64.ln(), 1e-12));
        assert!(close(
            ln_gamma(0.5),
            std::f64::consts::PI.sqrt().ln(),
            1e-12
        ));
    }

    #[test]
    fn welch_matches_a_hand_computed_test() {
        // Means 2.5 and 6, variances 5/3 and 10: se^2 = 5/12 + 2 = 29/12, t = -3.5 / 1.55456
        // = -2.25144, df = (29/12)^2 / ((5/12)^2 / 3 + 2^2 / 4) = 5.52079; p = 0.0691336
        // (scipy: 0.06913359319239237).
        let p = welch(&[1., 2., 3., 4.], &[2., 4., 6., 8., 10.]).unwrap();
        assert!(close(p, 0.069_133_593_192, 1e-9), "{p}");
        // scipy: t = -3.60588, df = 4.25693, p = 0.02035994050701977.
        let p = welch(&[10.1, 9.8, 11.3], &[12.0, 13.5, 11.9, 12.7]).unwrap();
        assert!(close(p, 0.020_359_940_507, 1e-9), "{p}");
        assert_eq!(welch(&[1.0], &[2.0, 3.0]), None);
        assert_eq!(welch(&[1.0, 1.0], &[2.0, 2.0]), None);
    }

    #[test]
    fn erfc_is_the_normal_tail() {
        // 2 P(Z >= 1) = 0.31731050786291415.
        assert!(close(
            erfc(1.0 / std::f64::consts::SQRT_2),
            0.317_310_508,
            1e-7
        ));
        assert!(close(erfc(-1.0) + erfc(1.0), 2.0, 1e-12));
    }
}
