//! Summary statistics: the one place for medians, nearest-rank percentiles and confidence
//! intervals (trial times, latencies, benchmark errors).

use serde::Serialize;

/// Mean, median and a 95 % confidence interval of the mean of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Lower end of the 95 % confidence interval of the mean (Student t).
    pub ci95_lo: f64,
    /// Upper end.
    pub ci95_hi: f64,
    /// Sample standard deviation.
    pub std: f64,
}

/// Two-sided 97.5 % quantile of Student's t with `df` degrees of freedom (table to 30, then
/// the normal value with a 1/df correction).
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        f64::NAN
    } else if df <= 30 {
        T[df - 1]
    } else {
        1.960 + 2.4 / df as f64
    }
}

/// The nearest-rank `q`-quantile of samples sorted ascending: the ⌈q·n⌉-th smallest
/// (1-based; at least the first). `q = 1` is the maximum.
///
/// The workspace's one percentile rule: the latency summaries ([`crate::soak::Latency`],
/// [`crate::decide_bench::Percentiles`]), the model-error spread
/// ([`crate::model_error::Spread`]) and the CLI's `bench lidar` and `bench serve` timings all
/// take their percentiles here.
///
/// # Panics
/// When `sorted` is empty.
///
/// # Examples
///
/// ```
/// use rtqmdp_experiments::stats::nearest_rank;
/// let v = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10];
/// assert_eq!((nearest_rank(&v, 0.5), nearest_rank(&v, 0.99), nearest_rank(&v, 0.0)), (5, 10, 1));
/// ```
pub fn nearest_rank<T: Copy>(sorted: &[T], q: f64) -> T {
    let n = sorted.len();
    sorted[((q * n as f64).ceil() as usize).clamp(1, n) - 1]
}

/// The median of samples sorted ascending: the middle one, or the mean of the two middle
/// ones; NaN when empty.
///
/// # Examples
///
/// ```
/// assert_eq!(rtqmdp_experiments::stats::median_sorted(&[1.0, 2.0, 3.0, 10.0]), 2.5);
/// ```
pub fn median_sorted(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// Sorts `xs` (NaN last) and returns its median ([`median_sorted`]).
pub fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    median_sorted(xs)
}

/// Summarises `xs`; `None` for an empty sample.
///
/// # Examples
///
/// ```
/// let s = rtqmdp_experiments::stats::summarize(&[1.0, 2.0, 3.0, 4.0]).unwrap();
/// assert_eq!((s.mean, s.median), (2.5, 2.5));
/// assert!(s.ci95_lo < 2.5 && s.ci95_hi > 2.5);
/// ```
pub fn summarize(xs: &[f64]) -> Option<Summary> {
    let n = xs.len();
    if n == 0 {
        return None;
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    let median = median(&mut xs.to_vec());
    let std = if n > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let half = if n > 1 {
        t975(n - 1) * std / (n as f64).sqrt()
    } else {
        f64::NAN
    };
    Some(Summary {
        n,
        mean,
        median,
        ci95_lo: mean - half,
        ci95_hi: mean + half,
        std,
    })
}

/// P(X ≤ k) for X ~ Poisson(`mean`), summed in log space.
fn poisson_cdf(k: u64, mean: f64) -> f64 {
    if mean <= 0.0 {
        return 1.0;
    }
    let mut log_term = -mean; // log P(X = 0)
    let mut sum = log_term.exp();
    for i in 1..=k {
        log_term += mean.ln() - (i as f64).ln();
        sum += log_term.exp();
    }
    sum.min(1.0)
}

/// The exact (Garwood) two-sided 95 % confidence interval of a Poisson mean from `k` events:
/// the means at which P(X ≥ k) and P(X ≤ k) are 2.5 %, found by bisection.
///
/// # Examples
///
/// ```
/// let (lo, hi) = rtqmdp_experiments::stats::poisson_interval95(0);
/// assert_eq!(lo, 0.0);
/// assert!((hi - 3.689).abs() < 1e-3);
/// let (lo, hi) = rtqmdp_experiments::stats::poisson_interval95(2);
/// assert!((lo - 0.2422).abs() < 1e-3 && (hi - 7.2247).abs() < 1e-3);
/// ```
pub fn poisson_interval95(k: u64) -> (f64, f64) {
    let bisect = |f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64| {
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let top = 10.0 + 4.0 * k as f64;
    // upper: P(X ≤ k | μ) = 0.025 (decreasing in μ)
    let hi = bisect(&|m| poisson_cdf(k, m) - 0.025, 0.0, top);
    // lower: P(X ≥ k | μ) = 1 − P(X ≤ k−1) = 0.025
    let lo = if k == 0 {
        0.0
    } else {
        bisect(&|m| poisson_cdf(k - 1, m) - 0.975, 0.0, top)
    };
    (lo, hi)
}
