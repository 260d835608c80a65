//! Metrics of recorded runs (docs/model-reference.md §10 and §10). Windows are half-open sample
//! ranges [a, b); `ts` is the sampling period of the recording.

use std::ops::Range;

/// Control total variation: Σ |u_{k+1} − u_k| over consecutive samples inside the window.
pub fn total_variation(u: &[f64], w: Range<usize>) -> f64 {
    let w = clamp(w, u.len());
    if w.len() < 2 {
        return 0.0;
    }
    u[w].windows(2).map(|p| (p[1] - p[0]).abs()).sum()
}

fn clamp(w: Range<usize>, n: usize) -> Range<usize> {
    w.start.min(n)..w.end.min(n)
}

pub fn max_abs_error(y: &[f64], r: &[f64], w: Range<usize>) -> f64 {
    clamp(w, y.len())
        .map(|k| (y[k] - r[k]).abs())
        .fold(0.0, f64::max)
}

pub fn rmse(y: &[f64], r: &[f64], w: Range<usize>) -> f64 {
    let w = clamp(w, y.len());
    let n = w.len().max(1) as f64;
    (w.map(|k| (y[k] - r[k]).powi(2)).sum::<f64>() / n).sqrt()
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepMetrics {
    pub overshoot: f64,
    /// None: not settled (the last sample of the window is outside the band).
    pub settling_time: Option<f64>,
    pub steady_state_error: f64,
}

pub const SETTLING_BAND_DEG: f64 = 0.5;

/// Step metrics of §10 for a step from r_old to r_new at sample `w.start`, over the
/// window w, with the steady-state error averaged over the last `ss_window_s` and the
/// settling band `band` (0.5° in §10).
pub fn step_metrics(
    y: &[f64],
    r_old: f64,
    r_new: f64,
    w: Range<usize>,
    ss_window_s: f64,
    band: f64,
    ts: f64,
) -> StepMetrics {
    let w = clamp(w, y.len());
    let ks = w.start;
    let overshoot = if r_new >= r_old {
        w.clone().map(|k| y[k] - r_new).fold(0.0, f64::max)
    } else {
        w.clone().map(|k| r_new - y[k]).fold(0.0, f64::max)
    };
    let outside = |k: usize| (y[k] - r_new).abs() > band;
    let last_out = w.clone().filter(|&k| outside(k)).max();
    let settling_time = match last_out {
        None => Some(0.0),
        Some(j) if j + 1 == w.end => None,
        Some(j) => Some((j + 1) as f64 * ts - ks as f64 * ts),
    };
    let t_end = w.end as f64 * ts;
    let ss: Vec<f64> = w
        .filter(|&k| k as f64 * ts >= t_end - ss_window_s)
        .map(|k| (y[k] - r_new).abs())
        .collect();
    let steady_state_error = ss.iter().sum::<f64>() / ss.len().max(1) as f64;
    StepMetrics {
        overshoot,
        settling_time,
        steady_state_error,
    }
}

/// Window [a, b) in seconds as a sample range.
pub fn window(a_s: f64, b_s: f64, ts: f64) -> Range<usize> {
    (a_s / ts).round() as usize..(b_s / ts).round() as usize
}

/// The largest value over the window (NaN-free data), or None when it is empty.
pub fn max_over(y: &[f64], w: Range<usize>) -> Option<f64> {
    let w = clamp(w, y.len());
    (!w.is_empty()).then(|| y[w].iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

pub fn min_over(y: &[f64], w: Range<usize>) -> Option<f64> {
    let w = clamp(w, y.len());
    (!w.is_empty()).then(|| y[w].iter().copied().fold(f64::INFINITY, f64::min))
}

/// The first sample of the window at which a Boolean signal (0/1) is true.
pub fn first_true(b: &[f64], w: Range<usize>) -> Option<usize> {
    clamp(w, b.len()).find(|&k| b[k] != 0.0)
}

/// The first sample j of the window from which a Boolean signal stays true to the
/// window's end; None when it is false at the last sample.
pub fn true_from(b: &[f64], w: Range<usize>) -> Option<usize> {
    let w = clamp(w, b.len());
    if w.is_empty() || b[w.end - 1] == 0.0 {
        return None;
    }
    let last_false = w.clone().filter(|&k| b[k] == 0.0).max();
    Some(last_false.map_or(w.start, |j| j + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TS: f64 = 0.005;

    fn first_order(n: usize, r_old: f64, r_new: f64, tau: f64, overshoot: f64) -> Vec<f64> {
        // a first-order rise with a known bump of `overshoot` deg at 1 s
        (0..n)
            .map(|k| {
                let t = k as f64 * TS;
                let bump = if (200..220).contains(&k) {
                    overshoot
                } else {
                    0.0
                };
                r_new + (r_old - r_new) * (-t / tau).exp() + bump
            })
            .collect()
    }

    #[test]
    fn step_metrics_on_known_signal() {
        // y = 20 - 10 exp(-t/0.5): |y - 20| > 0.5 until t = 0.5 ln 20 = 1.4979 s
        let y = first_order(2000, 10.0, 20.0, 0.5, 0.0);
        let m = step_metrics(&y, 10.0, 20.0, 0..2000, 2.0, 0.5, TS);
        let t_cross = 0.5 * 20f64.ln();
        let ts = m.settling_time.unwrap();
        assert!(
            ts >= t_cross && ts <= t_cross + TS + 1e-12,
            "{ts} vs {t_cross}"
        );
        assert_eq!(m.overshoot, 0.0);
        assert!(m.steady_state_error < 1e-6);
        // a 1.5 deg bump above the target at 1 s is the overshoot, and keeps it unsettled until it ends
        let y = first_order(2000, 10.0, 20.0, 0.1, 1.5);
        let m = step_metrics(&y, 10.0, 20.0, 0..2000, 2.0, 0.5, TS);
        // the bump's last sample (k = 219) sits highest: 1.5 − 10·exp(−1.095/0.1)
        assert!((m.overshoot - (1.5 - 10.0 * (-(219.0 * TS) / 0.1).exp())).abs() < 1e-12);
        assert!((m.settling_time.unwrap() - 220.0 * TS).abs() < 1e-12);
        // downward step: overshoot is below the target
        let y: Vec<f64> = (0..100).map(|k| if k == 50 { 9.2 } else { 10.0 }).collect();
        assert!((step_metrics(&y, 20.0, 10.0, 0..100, 0.1, 0.5, TS).overshoot - 0.8).abs() < 1e-12);
        // never inside the band at the end: not settled
        let y = vec![0.0; 100];
        assert_eq!(
            step_metrics(&y, 0.0, 5.0, 0..100, 0.1, 0.5, TS).settling_time,
            None
        );
        // always inside: 0
        let y = vec![5.2; 100];
        let m = step_metrics(&y, 0.0, 5.0, 0..100, 0.1, 0.5, TS);
        assert_eq!(m.settling_time, Some(0.0));
        assert!((m.steady_state_error - 0.2).abs() < 1e-12);
    }

    #[test]
    fn total_variation_and_errors() {
        let u = [0.0, 0.4, 0.0, 0.4, 0.4, 0.1];
        assert!((total_variation(&u, 0..6) - 1.5).abs() < 1e-15);
        assert!((total_variation(&u, 2..4) - 0.4).abs() < 1e-15);
        assert_eq!(total_variation(&u, 3..4), 0.0);
        let y = [1.0, 2.0, 3.0, 4.0];
        let r = [1.0, 1.0, 1.0, 1.0];
        assert_eq!(max_abs_error(&y, &r, 0..4), 3.0);
        assert!((rmse(&y, &r, 0..4) - (14.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert!((rmse(&y, &r, 1..3) - (5.0f64 / 2.0).sqrt()).abs() < 1e-15);
        assert_eq!(window(10.0, 20.0, TS), 2000..4000);
        let b = [0.0, 1.0, 0.0, 1.0, 1.0];
        assert_eq!(
            (
                first_true(&b, 0..5),
                true_from(&b, 0..5),
                true_from(&b, 0..3)
            ),
            (Some(1), Some(3), None)
        );
        assert_eq!(true_from(&[1.0, 1.0], 0..2), Some(0));
        assert_eq!(
            (max_over(&y, 0..4), min_over(&y, 1..4), max_over(&y, 2..2)),
            (Some(4.0), Some(2.0), None)
        );
    }
}
