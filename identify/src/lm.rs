//! Levenberg–Marquardt for a least-squares fit inside box bounds, on nalgebra.
//!
//! Written here rather than taken from a crate (the `levenberg-marquardt` crate is
//! MINPACK's algorithm on nalgebra, and good) because this fit needs three things that
//! crate does not offer: box bounds on the parameters, a model that may *refuse* a
//! proposed parameter set (the plant's own validity check; a refused trial must count as
//! a failed step, never reach the model), and a finite-difference Jacobian whose step
//! we choose, because the plant's output is only piecewise smooth in its parameters
//! (see [`Options::fd_step`]). The algorithm is Marquardt's, with his diagonal scaling
//! (so the damping does not depend on the parameters' units) and Nielsen's update of
//! the damping factor.
//!
//! **The final smoothing step.** Because of those teeth, the sum of squares is rough on
//! the scale of the estimates' own standard errors: next to the smooth trend it has
//! narrow local minima, and Levenberg–Marquardt, which accepts only steps that lower
//! it, can stop in one of them several standard errors from the trend's minimum. So,
//! once it stops, the fit takes the Gauss–Newton target p − (JᵀJ)⁻¹Jᵀr(p) (with the
//! trend Jacobian J of the optimum) from probe points spread around the optimum along
//! each parameter, at ±1.25, ±2.5, … ±10 standard errors, and moves to their mean:
//! each target is the trend's minimum seen through one tooth, and the mean averages the
//! teeth out. On the plant (h and cp, 100 noisy recordings) this brought the RMS of the
//! errors over their standard errors from 1.5 to 1.0 for cp, and kept h at 1.0.

use nalgebra::{DMatrix, DVector};

/// Settings of the fit.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Relative step of the central differences: parameter j moves by
    /// ±fd_step·max(|p_j|, 1e-3·(hi_j − lo_j)).
    ///
    /// The plant's angle is a piecewise smooth function of its parameters: the branch
    /// and slack switches are decided at the RK4 stages of fixed substeps, so a small
    /// parameter change that moves a switch across a stage point shifts the trajectory
    /// by a small jump. Between jumps the local slope can be far from the slope over any
    /// useful range (for h after a cooling, 1.7 deg per W/(m²·K) locally against
    /// 0.004 over 1 %). Steps below about 1e-3 relative see the teeth; 1e-2 sees the
    /// trend, and agrees with 3e-3 and 3e-2 within 1–3 %.
    pub fd_step: f64,
    pub max_iterations: usize,
    /// Stop when an accepted step moves every parameter by less than this, relative
    /// to its finite-difference step.
    pub xtol: f64,
    /// Stop when an accepted step lowers the sum of squares by less than this, relative.
    pub ftol: f64,
    /// Probe points per side and parameter of the final smoothing step (0: no step).
    pub smoothing_probes: usize,
    /// Budget: the fit stops (and says so) after this many model runs ...
    pub max_evaluations: usize,
    /// ... or this many seconds, whichever comes first.
    pub max_seconds: f64,
}

/// Where the fit is, after each accepted step (for progress output).
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    pub iteration: usize,
    pub evaluations: usize,
    pub ssr: f64,
    pub p: &'a [f64],
    pub elapsed_s: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            fd_step: 1e-2,
            max_iterations: 100,
            xtol: 1e-6,
            ftol: 1e-10,
            smoothing_probes: 8,
            max_evaluations: 2000,
            max_seconds: 600.0,
        }
    }
}

/// The result of a fit.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub p: Vec<f64>,
    pub residuals: DVector<f64>,
    /// The finite-difference Jacobian at `p`.
    pub jacobian: DMatrix<f64>,
    pub ssr: f64,
    /// Jacobians computed (one per iteration).
    pub iterations: usize,
    /// Residual evaluations (model runs), refused ones included.
    pub evaluations: usize,
    /// Proposed sets the model refused (they were not run).
    pub refused: usize,
    pub stop: String,
    /// Parameters that ended on a bound.
    pub at_bound: Vec<bool>,
    /// Where Levenberg–Marquardt stopped, before the smoothing step.
    pub p_lm: Vec<f64>,
    /// What the smoothing step did.
    pub smoothing: String,
    /// Per parameter, the part of the uncertainty that comes from the roughness of the
    /// model's output (the spread of the smoothing step's targets; zero without it).
    /// Not included in the standard errors of the Jacobian formula.
    pub roughness: Vec<f64>,
    /// The fit stopped on its budget, not on convergence.
    pub out_of_budget: bool,
}

/// Standard errors σ·sqrt(diag((JᵀJ)⁻¹)) with σ² = ssr/(n − p), if JᵀJ is invertible.
pub fn standard_errors(jac: &DMatrix<f64>, ssr: f64) -> Option<Vec<f64>> {
    let (n, p) = jac.shape();
    let inv = (jac.transpose() * jac).try_inverse()?;
    let s2 = ssr / (n.saturating_sub(p)).max(1) as f64;
    Some((0..p).map(|i| (s2 * inv[(i, i)]).max(0.0).sqrt()).collect())
}

/// A residual function: the residuals at a parameter vector, or a refusal (a set the
/// model does not accept).
pub trait Residuals {
    fn eval(&mut self, p: &[f64]) -> Result<Vec<f64>, String>;
}

impl<F: FnMut(&[f64]) -> Result<Vec<f64>, String>> Residuals for F {
    fn eval(&mut self, p: &[f64]) -> Result<Vec<f64>, String> {
        self(p)
    }
}

struct Counter<'a, R: Residuals> {
    f: &'a mut R,
    evaluations: usize,
    refused: usize,
}

impl<R: Residuals> Counter<'_, R> {
    fn eval(&mut self, p: &[f64]) -> Option<DVector<f64>> {
        self.evaluations += 1;
        match self.f.eval(p) {
            Ok(r) if r.iter().all(|v| v.is_finite()) => Some(DVector::from_vec(r)),
            _ => {
                self.refused += 1;
                None
            }
        }
    }
}

fn steps(p: &[f64], lo: &[f64], hi: &[f64], rel: f64) -> Vec<f64> {
    p.iter()
        .zip(lo.iter().zip(hi))
        .map(|(&x, (&l, &h))| rel * x.abs().max(1e-3 * (h - l)))
        .collect()
}

fn jacobian<R: Residuals>(
    c: &mut Counter<R>,
    p: &[f64],
    r0: &DVector<f64>,
    lo: &[f64],
    hi: &[f64],
    rel: f64,
) -> Result<DMatrix<f64>, String> {
    let h = steps(p, lo, hi, rel);
    let mut j = DMatrix::zeros(r0.len(), p.len());
    for k in 0..p.len() {
        let shifted = |s: f64| {
            let mut q = p.to_vec();
            q[k] += s;
            (q[k] >= lo[k] && q[k] <= hi[k]).then_some(q)
        };
        let plus = shifted(h[k]).and_then(|q| c.eval(&q));
        let minus = shifted(-h[k]).and_then(|q| c.eval(&q));
        let col = match (plus, minus) {
            (Some(a), Some(b)) => (a - b) / (2.0 * h[k]),
            (Some(a), None) => (a - r0) / h[k],
            (None, Some(b)) => (r0 - b) / h[k],
            (None, None) => {
                return Err(format!(
                    "parameter {} cannot be varied by ±{} from {}: the model refuses both sides",
                    k + 1,
                    h[k],
                    p[k]
                ))
            }
        };
        j.set_column(k, &col);
    }
    Ok(j)
}

/// Minimise the sum of squared residuals over `lo ≤ p ≤ hi`, from `p0` (inside the
/// bounds, and accepted by the model).
pub fn fit<R: Residuals>(
    f: &mut R,
    p0: &[f64],
    lo: &[f64],
    hi: &[f64],
    opt: &Options,
) -> Result<Outcome, String> {
    fit_with_progress(f, p0, lo, hi, opt, &mut |_| {})
}

/// [`fit`], calling `progress` at the start and after every accepted step.
pub fn fit_with_progress<R: Residuals>(
    f: &mut R,
    p0: &[f64],
    lo: &[f64],
    hi: &[f64],
    opt: &Options,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Outcome, String> {
    let t0 = std::time::Instant::now();
    let n = p0.len();
    let mut c = Counter {
        f,
        evaluations: 0,
        refused: 0,
    };
    let mut p = p0.to_vec();
    let mut r = c
        .eval(&p)
        .ok_or("the model refuses the start values of the fit")?;
    let mut ssr = r.norm_squared();
    let mut mu = 1e-3;
    let mut nu = 2.0;
    let mut iterations = 0;
    let stop;
    let mut jac = jacobian(&mut c, &p, &r, lo, hi, opt.fd_step)?;
    let mut out_of_budget = false;
    'outer: loop {
        progress(&Progress {
            iteration: iterations,
            evaluations: c.evaluations,
            ssr,
            p: &p,
            elapsed_s: t0.elapsed().as_secs_f64(),
        });
        if iterations >= opt.max_iterations {
            stop = format!("{} iterations without convergence", opt.max_iterations);
            break;
        }
        iterations += 1;
        let a = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let dmax = a.diagonal().max();
        let d = a
            .diagonal()
            .map(|x| x.max(1e-12 * dmax).max(f64::MIN_POSITIVE));
        let fd = steps(&p, lo, hi, opt.fd_step);
        loop {
            let (e, t) = (c.evaluations, t0.elapsed().as_secs_f64());
            if e >= opt.max_evaluations || t >= opt.max_seconds {
                stop = format!(
                    "OUT OF BUDGET after {e} model runs and {t:.1} s (budget {} runs, {} s): not converged, the values are where the fit stopped",
                    opt.max_evaluations, opt.max_seconds
                );
                out_of_budget = true;
                break 'outer;
            }
            let mut m = a.clone();
            for i in 0..n {
                m[(i, i)] += mu * d[i];
            }
            let delta = match m.cholesky() {
                Some(ch) => ch.solve(&(-&g)),
                None => {
                    mu *= nu;
                    nu *= 2.0;
                    continue;
                }
            };
            let trial: Vec<f64> = (0..n)
                .map(|i| (p[i] + delta[i]).clamp(lo[i], hi[i]))
                .collect();
            let taken = DVector::from_fn(n, |i, _| trial[i] - p[i]);
            let small = (0..n).all(|i| taken[i].abs() <= opt.xtol * fd[i]);
            if small {
                stop = "the step became negligible".into();
                break 'outer;
            }
            let predicted = -(2.0 * g.dot(&taken) + (&a * &taken).dot(&taken));
            match c.eval(&trial) {
                Some(rt) if rt.norm_squared() < ssr => {
                    let st = rt.norm_squared();
                    let rho = if predicted > 0.0 {
                        (ssr - st) / predicted
                    } else {
                        0.0
                    };
                    mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    nu = 2.0;
                    let gain = (ssr - st) / ssr.max(f64::MIN_POSITIVE);
                    p = trial;
                    r = rt;
                    ssr = st;
                    jac = jacobian(&mut c, &p, &r, lo, hi, opt.fd_step)?;
                    if gain < opt.ftol || ssr == 0.0 {
                        stop = "the sum of squares stopped falling".into();
                        break 'outer;
                    }
                    break;
                }
                _ => {
                    mu *= nu;
                    nu *= 2.0;
                    if nu > 1e15 {
                        stop = "no step lowers the sum of squares (a minimum at this resolution)"
                            .into();
                        break 'outer;
                    }
                }
            }
        }
    }
    let p_lm = p.clone();
    // Past the budget, the smoothing step's probes would spend more of it.
    let probes = if out_of_budget {
        0
    } else {
        opt.smoothing_probes
    };
    let sm = smooth(&mut c, &jac, &p, ssr, lo, hi, probes);
    if let Some((q, rq)) = sm.moved {
        p = q;
        ssr = rq.norm_squared();
        r = rq;
    }
    let at_bound = (0..n).map(|i| p[i] <= lo[i] || p[i] >= hi[i]).collect();
    Ok(Outcome {
        p,
        residuals: r,
        jacobian: jac,
        ssr,
        iterations,
        evaluations: c.evaluations,
        refused: c.refused,
        stop,
        at_bound,
        p_lm,
        smoothing: sm.what,
        roughness: sm.spread,
        out_of_budget,
    })
}

struct Smoothed {
    /// The new point and its residuals, if the step was taken.
    moved: Option<(Vec<f64>, DVector<f64>)>,
    what: String,
    /// Standard deviation of the mean target from the teeth (zeros without the step).
    spread: Vec<f64>,
}

/// The final smoothing step (see the module's documentation).
fn smooth<R: Residuals>(
    c: &mut Counter<R>,
    jac: &DMatrix<f64>,
    p: &[f64],
    ssr: f64,
    lo: &[f64],
    hi: &[f64],
    per_side: usize,
) -> Smoothed {
    let n = p.len();
    let kept = |what: &str| Smoothed {
        moved: None,
        what: what.to_owned(),
        spread: vec![0.0; n],
    };
    if per_side == 0 {
        return kept("no smoothing step");
    }
    if ssr == 0.0 {
        return kept("no smoothing step: the fit is exact");
    }
    let (Some(se), Some(inv)) = (
        standard_errors(jac, ssr),
        (jac.transpose() * jac).try_inverse(),
    ) else {
        return kept("no smoothing step: JᵀJ is singular");
    };
    let gn = inv * jac.transpose();
    const REACH: f64 = 10.0;
    let mut probes = vec![p.to_vec()];
    for j in 0..n {
        for k in 1..=per_side {
            for sign in [-1.0, 1.0] {
                let mut q = p.to_vec();
                q[j] += sign * REACH * se[j] * k as f64 / per_side as f64;
                if q[j] >= lo[j] && q[j] <= hi[j] {
                    probes.push(q);
                }
            }
        }
    }
    let targets: Vec<Vec<f64>> = probes
        .iter()
        .filter_map(|q| {
            let d = &gn * c.eval(q)?;
            Some((0..n).map(|i| q[i] - d[i]).collect())
        })
        .collect();
    let m = targets.len();
    if m < 3 {
        return kept("no smoothing step: too few probe points were accepted");
    }
    let mean: Vec<f64> = (0..n)
        .map(|i| targets.iter().map(|t| t[i]).sum::<f64>() / m as f64)
        .collect();
    // The targets differ only by the teeth they were seen through (the data are the
    // same): their spread is that part of the uncertainty. The data's own tooth adds as
    // much again, the mean's error 1/m of it.
    let spread: Vec<f64> = (0..n)
        .map(|i| {
            let v = targets
                .iter()
                .map(|t| (t[i] - mean[i]).powi(2))
                .sum::<f64>()
                / (m - 1) as f64;
            (v * (1.0 + 1.0 / m as f64)).sqrt()
        })
        .collect();
    let target: Vec<f64> = (0..n).map(|i| mean[i].clamp(lo[i], hi[i])).collect();
    let z = (0..n)
        .map(|i| (target[i] - p[i]).abs() / se[i])
        .fold(0.0, f64::max);
    if z.is_nan() || z > REACH {
        return kept(&format!(
            "smoothing step refused: its target lies {z:.1} standard errors away, beyond the probes' reach"
        ));
    }
    match c.eval(&target) {
        Some(rt) => Smoothed {
            moved: Some((target, rt)),
            what: format!(
                "moved by {z:.2} standard errors to the mean of {m} Gauss-Newton targets"
            ),
            spread,
        },
        None => kept("smoothing step refused: the model refuses its target"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_inside_bounds() {
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (-0.7 * t).exp()).collect();
        let mut f = |p: &[f64]| -> Result<Vec<f64>, String> {
            Ok(t.iter()
                .zip(&y)
                .map(|(t, y)| p[0] * (-p[1] * t).exp() - y)
                .collect())
        };
        let opt = Options {
            fd_step: 1e-6,
            ..Options::default()
        };
        let o = fit(&mut f, &[1.0, 0.2], &[0.0, 0.0], &[10.0, 10.0], &opt).unwrap();
        assert!(
            (o.p[0] - 2.0).abs() < 1e-6 && (o.p[1] - 0.7).abs() < 1e-6,
            "{o:?}"
        );
        // A bound that excludes the truth: the fit ends on it.
        let o = fit(&mut f, &[1.0, 0.2], &[0.0, 0.0], &[1.5, 10.0], &opt).unwrap();
        assert_eq!(o.p[0], 1.5);
        assert_eq!(o.at_bound, vec![true, false]);
    }

    #[test]
    fn a_refused_set_is_a_failed_step() {
        // The model refuses p > 1.2; the minimum (at 2) lies beyond, so the fit stops
        // below 1.2 and never evaluates a refused set as if it were valid.
        let mut seen_max = 0.0f64;
        let mut f = |p: &[f64]| -> Result<Vec<f64>, String> {
            if p[0] > 1.2 {
                return Err("refused".into());
            }
            seen_max = seen_max.max(p[0]);
            Ok(vec![p[0] - 2.0, 0.5 * (p[0] - 2.0)])
        };
        let o = fit(&mut f, &[0.5], &[0.0], &[10.0], &Options::default()).unwrap();
        assert!(o.p[0] <= 1.2 && o.p[0] > 1.0, "{o:?}");
        assert!(o.refused > 0);
        assert!(seen_max <= 1.2);
    }
}
