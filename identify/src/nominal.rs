//! The nominal linear model θ⃛ = a0 + a1·θ + a2·θ̇ + a3·θ̈ + ĝ·u (θ in deg, u in A),
//! identified by state-variable-filter (SVF) least squares.
//!
//! The angle and the current pass through F(s) = λ⁴/(s + λ)⁴. Its companion-form
//! realisation has the states F·x, s·F·x, s²·F·x and s³·F·x, so one filter gives every
//! derivative the regression needs without differentiating the noisy data. The filter is
//! discretised exactly with the matrix exponential: between two samples the angle is
//! taken as the straight line joining them (first-order hold), the current as held at
//! its sample value (zero-order hold, which is how it drove the plant), and the constant
//! 1 is exact either way. The filters start from the zero state at the first sample.
//! Then s³Fθ is regressed on [F·1, Fθ, sFθ, s²Fθ, Fu] over the samples after the
//! discarded start, where the filters' own transient has died out.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, SMatrix, Vector4};
use serde::Serialize;

use crate::data::Recording;

/// Settings of the identification.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Filter bandwidth λ (rad/s).
    pub lambda: f64,
    /// Start of the recording left out of the regression (s).
    pub discard: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            lambda: 10.0,
            discard: 2.0,
        }
    }
}

impl Options {
    /// The shortest recording these settings can use (s): the discarded start, then ten
    /// filter time constants 1/λ of data to regress on.
    pub fn min_duration(&self) -> f64 {
        self.discard + 10.0 / self.lambda
    }
}

/// How a signal is held between samples when it enters the filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// Constant at the sample value over [t_k, t_{k+1}).
    Zero,
    /// The straight line from the sample at t_k to the one at t_{k+1}.
    First,
}

/// The discretised filter: z_{k+1} = Φ·z_k + Γ0·x_k + Γ1·(x_{k+1} − x_k).
#[derive(Clone, Copy, Debug)]
pub struct Filter {
    pub phi: Matrix4<f64>,
    pub gamma0: Vector4<f64>,
    pub gamma1: Vector4<f64>,
}

impl Filter {
    /// Exact discretisation of F(s) = λ⁴/(s + λ)⁴ at step `ts`.
    ///
    /// State z = [F·x, sF·x, s²F·x, s³F·x] of ż = A·z + B·x, with A the companion matrix
    /// of (s + λ)⁴ and B = [0, 0, 0, λ⁴]. With the input written as x(t_k + τ) =
    /// x_k + (x_{k+1} − x_k)·τ/ts, the system augmented by the input and its slope,
    ///
    /// ```text
    /// d/dτ [z, v, w] = [A·z + B·v, w/ts, 0],   v(0) = x_k, w(0) = x_{k+1} − x_k,
    /// ```
    ///
    /// is linear and autonomous, so one matrix exponential of the 6×6 augmented matrix
    /// over ts gives Φ = e^{A·ts} and both input columns exactly.
    pub fn new(lambda: f64, ts: f64) -> Self {
        let l = lambda;
        let mut m = SMatrix::<f64, 6, 6>::zeros();
        m[(0, 1)] = 1.0;
        m[(1, 2)] = 1.0;
        m[(2, 3)] = 1.0;
        m[(3, 0)] = -l.powi(4);
        m[(3, 1)] = -4.0 * l.powi(3);
        m[(3, 2)] = -6.0 * l * l;
        m[(3, 3)] = -4.0 * l;
        m[(3, 4)] = l.powi(4);
        m[(4, 5)] = 1.0 / ts;
        let e = (m * ts).exp();
        Filter {
            phi: e.fixed_view::<4, 4>(0, 0).into_owned(),
            gamma0: e.fixed_view::<4, 1>(0, 4).into_owned(),
            gamma1: e.fixed_view::<4, 1>(0, 5).into_owned(),
        }
    }

    /// The four filtered signals [F·x, sF·x, s²F·x, s³F·x] at every sample, from the
    /// zero state at the first sample.
    pub fn apply(&self, x: &[f64], hold: Hold) -> [Vec<f64>; 4] {
        let mut out: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(x.len()));
        let mut z = Vector4::zeros();
        for k in 0..x.len() {
            for (i, o) in out.iter_mut().enumerate() {
                o.push(z[i]);
            }
            if k + 1 == x.len() {
                break;
            }
            let slope = match hold {
                Hold::Zero => 0.0,
                Hold::First => x[k + 1] - x[k],
            };
            z = self.phi * z + self.gamma0 * x[k] + self.gamma1 * slope;
        }
        out
    }
}

/// A pole of the model (1/s).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
}

/// The identified nominal model and how well it fits.
#[derive(Clone, Debug, Serialize)]
pub struct Nominal {
    pub a0: f64,
    pub a1: f64,
    pub a2: f64,
    pub a3: f64,
    pub g_hat: f64,
    /// Roots of s³ − a3·s² − a2·s − a1 (a0 only shifts the equilibrium).
    pub poles: Vec<Pole>,
    /// RMS of the regression residual (deg/s³).
    pub regression_residual_rms: f64,
    /// RMSE of the open-loop simulated angle against the recorded one (deg), all samples.
    pub simulation_rmse: f64,
    pub lambda: f64,
    pub discard_s: f64,
    pub sample_time_s: f64,
    /// Samples in the regression (the first one's index, and how many).
    pub first_regression_sample: usize,
    pub regression_samples: usize,
    /// What the user should know before using the model: unstable poles, a poor
    /// open-loop fit (each says why). Empty when none applies.
    pub warnings: Vec<String>,
    /// The open-loop simulated angle at every sample (deg); not written to the JSON.
    #[serde(skip)]
    pub simulated: Vec<f64>,
}

impl Nominal {
    pub fn coefficients(&self) -> [f64; 5] {
        [self.a0, self.a1, self.a2, self.a3, self.g_hat]
    }
}

/// The first sample at or after `t0 + discard` (a sample within 1e-9·ts of it counts).
fn first_after(discard: f64, ts: f64) -> usize {
    let k = discard / ts;
    let r = k.round();
    if (k - r).abs() <= 1e-9 * k.max(1.0) {
        r as usize
    } else {
        k.ceil() as usize
    }
}

/// SVF least squares on a recording.
pub fn identify(rec: &Recording, opt: &Options) -> Result<Nominal, String> {
    if !(opt.lambda.is_finite() && opt.lambda > 0.0) {
        return Err(format!(
            "lambda = {}: must be a positive number of rad/s",
            opt.lambda
        ));
    }
    if !(opt.discard.is_finite() && opt.discard >= 0.0) {
        return Err(format!("discard = {} s: must be >= 0", opt.discard));
    }
    rec.require_duration(
        opt.min_duration(),
        &format!(
        "the identification (the discarded {} s plus ten filter time constants 1/lambda = {} s)",
        opt.discard,
        1.0 / opt.lambda
    ),
    )?;
    let ts = rec.ts;
    let n = rec.len();
    // The filter must be slow against the sampling, or its states are the samples
    // themselves and the regression returns zeros (a time column in ms read as s).
    let nyquist = std::f64::consts::PI / ts;
    if opt.lambda > MAX_LAMBDA_NYQUIST * nyquist {
        return Err(format!(
            "{}: lambda = {} rad/s with Ts = {ts} s: the filter time constant 1/lambda = {} s spans {:.3} samples; \
             lambda must stay below {MAX_LAMBDA_NYQUIST} of the Nyquist frequency pi/Ts = {nyquist:.4} rad/s. \
             Is the time column in seconds (a column in ms gives Ts = 5 s for a 200 Hz rig)?",
            rec.source,
            opt.lambda,
            1.0 / opt.lambda,
            1.0 / (opt.lambda * ts)
        ));
    }
    let f = Filter::new(opt.lambda, ts);
    let th = f.apply(&rec.angle, Hold::First);
    let fu = f.apply(&rec.current, Hold::Zero);
    let f1 = f.apply(&vec![1.0; n], Hold::Zero);
    let k0 = first_after(opt.discard, ts);
    let rows = n - k0;
    let a = DMatrix::from_fn(rows, 5, |r, c| {
        let k = k0 + r;
        match c {
            0 => f1[0][k],
            1 => th[0][k],
            2 => th[1][k],
            3 => th[2][k],
            _ => fu[0][k],
        }
    });
    let b = DVector::from_fn(rows, |r, _| th[3][k0 + r]);
    let svd = a.clone().svd(true, true);
    let x = svd.solve(&b, 1e-14)?;
    let resid = &a * &x - &b;
    let regression_residual_rms = (resid.norm_squared() / rows as f64).sqrt();
    let coef = [x[0], x[1], x[2], x[3], x[4]];
    // An angle that does not move (after the filters' start) leaves nothing to regress.
    let seen = &rec.angle[k0..];
    let mean = seen.iter().sum::<f64>() / rows as f64;
    let still = seen
        .iter()
        .all(|x| (x - mean).abs() <= 1e-9 * (1.0 + mean.abs()));
    if still {
        return Err(format!(
            "{}: the angle does not move: it stays at {mean} deg after the discarded {} s, so there is nothing \
             to identify (an unplugged encoder, or the wrong column?)",
            rec.source, opt.discard
        ));
    }
    if coef.iter().all(|c| c.abs() < ZERO_COEFFICIENT) || coef[4] == 0.0 {
        return Err(format!(
            "{}: the identification found nothing: a0 … g_hat = {coef:?} (all below {ZERO_COEFFICIENT:e}, or no input \
             gain); the regression target s^3*F*theta has RMS {:.3e} deg/s^3. Check the time unit (s, Ts = {ts} s here), \
             that the angle moves, and that the current varies",
            rec.source,
            (b.norm_squared() / rows as f64).sqrt(),
        ));
    }
    let simulated = simulate(rec.angle[0], &rec.current, coef, ts);
    let simulation_rmse = rmse(&simulated, &rec.angle);
    let p = poles(coef[1], coef[2], coef[3]);
    let warnings = warnings(&p, simulation_rmse, &rec.angle);
    Ok(Nominal {
        a0: coef[0],
        a1: coef[1],
        a2: coef[2],
        a3: coef[3],
        g_hat: coef[4],
        poles: p,
        regression_residual_rms,
        simulation_rmse,
        lambda: opt.lambda,
        discard_s: opt.discard,
        sample_time_s: ts,
        first_regression_sample: k0,
        regression_samples: rows,
        warnings,
        simulated,
    })
}

/// λ may be at most this fraction of the Nyquist frequency π/Ts.
pub const MAX_LAMBDA_NYQUIST: f64 = 0.1;
/// Coefficients all below this (the printed precision) are no model.
pub const ZERO_COEFFICIENT: f64 = 5e-8;
/// An open-loop RMSE above this fraction of the angle's standard deviation is a poor fit.
pub const POOR_FIT: f64 = 0.25;

fn warnings(poles: &[Pole], sim_rmse: f64, angle: &[f64]) -> Vec<String> {
    let mut w = Vec::new();
    let n = angle.len() as f64;
    let mean = angle.iter().sum::<f64>() / n;
    let sd = (angle.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / n).sqrt();
    let unstable: Vec<String> = poles
        .iter()
        .filter(|p| p.re > 0.0)
        .map(|p| format!("{:.4}{:+.4}j", p.re, p.im))
        .collect();
    if !unstable.is_empty() {
        w.push(format!(
            "the model is unstable: pole(s) {} 1/s have a positive real part, so its open-loop response grows \
             without bound (a closed-loop design on it may still work; an open-loop prediction will not)",
            unstable.join(", ")
        ));
    }
    if !sim_rmse.is_finite() || sim_rmse >= sd {
        w.push(format!(
            "the open-loop fit is worse than the data's own variance: RMSE {sim_rmse:.4} deg against the angle's \
             standard deviation {sd:.4} deg (a constant at the mean would do better)"
        ));
    } else if sim_rmse > POOR_FIT * sd {
        w.push(format!(
            "the open-loop fit is poor: RMSE {sim_rmse:.4} deg is {:.0} % of the angle's standard deviation {sd:.4} deg \
             (warned above {:.0} %); the linear model does not reproduce this recording open loop",
            100.0 * sim_rmse / sd,
            100.0 * POOR_FIT
        ));
    }
    w
}

/// Roots of s³ − a3·s² − a2·s − a1, the characteristic polynomial of
/// θ⃛ = a1·θ + a2·θ̇ + a3·θ̈: the eigenvalues of its companion matrix, sorted by real part.
pub fn poles(a1: f64, a2: f64, a3: f64) -> Vec<Pole> {
    let c = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, a1, a2, a3);
    let mut p: Vec<Pole> = c
        .complex_eigenvalues()
        .iter()
        .map(|z| Pole { re: z.re, im: z.im })
        .collect();
    p.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
    p
}

/// The model simulated open loop by classical RK4 with step `ts` and u held over each
/// step, from [θ0, 0, 0]: the angle (deg) at every sample.
pub fn simulate(theta0: f64, u: &[f64], coef: [f64; 5], ts: f64) -> Vec<f64> {
    let [a0, a1, a2, a3, g] = coef;
    let f = |x: [f64; 3], uk: f64| [x[1], x[2], a0 + a1 * x[0] + a2 * x[1] + a3 * x[2] + g * uk];
    let mut x = [theta0, 0.0, 0.0];
    let mut out = Vec::with_capacity(u.len());
    for &uk in u {
        out.push(x[0]);
        let k1 = f(x, uk);
        let k2 = f(std::array::from_fn(|i| x[i] + ts / 2.0 * k1[i]), uk);
        let k3 = f(std::array::from_fn(|i| x[i] + ts / 2.0 * k2[i]), uk);
        let k4 = f(std::array::from_fn(|i| x[i] + ts * k3[i]), uk);
        x = std::array::from_fn(|i| x[i] + ts / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    out
}

/// Root mean square of a − b.
pub fn rmse(a: &[f64], b: &[f64]) -> f64 {
    let s: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (s / a.len().max(1) as f64).sqrt()
}
