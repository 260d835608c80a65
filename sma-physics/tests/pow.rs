//! src/pow.rs against libm::pow and, where the two differ, against a double-double
//! reference (relative error about 2^-94, so it tells the correctly rounded result apart
//! in all but the hardest cases); exact cases; the fallback's bits.

use sma_physics::pow::pow;

/// xorshift64: fixed seeds, the same inputs on every run and platform.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Log-uniform in [lo, hi].
    fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (self.range(lo.ln(), hi.ln())).exp()
    }
}

/// The distance of two finite doubles of the same sign in units in the last place.
fn ulps_apart(a: f64, b: f64) -> u64 {
    assert!(
        a.is_finite() && b.is_finite() && (a >= 0.0) == (b >= 0.0),
        "{a} {b}"
    );
    a.to_bits().abs_diff(b.to_bits())
}

// ---------------------------------------------------------------- double-double reference

#[derive(Clone, Copy)]
struct Dd(f64, f64);

fn two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    let bb = s - a;
    Dd(s, (a - (s - bb)) + (b - bb))
}

fn add(a: Dd, b: Dd) -> Dd {
    let s = two_sum(a.0, b.0);
    let t = two_sum(a.1, b.1);
    let s = two_sum(s.0, s.1 + t.0);
    two_sum(s.0, s.1 + t.1)
}

fn mul(a: Dd, b: Dd) -> Dd {
    let p = a.0 * b.0;
    let e = a.0.mul_add(b.0, -p) + (a.0 * b.1 + a.1 * b.0);
    two_sum(p, e)
}

fn scale(a: Dd, s: f64) -> Dd {
    Dd(a.0 * s, a.1 * s)
}

const LN2: Dd = Dd(std::f64::consts::LN_2, 2.3190468138462996e-17);

/// exp(x) to about 2^-100 relative, for |x.0| < 709.
fn exp_dd(x: Dd) -> Dd {
    let k = (x.0 / LN2.0).round();
    let t = add(x, mul(Dd(-k, 0.0), LN2));
    // exp(t / 2^10) by its Taylor series, then squared 10 times.
    let u = scale(t, 1.0 / 1024.0);
    let mut s = Dd(1.0, 0.0);
    for n in (1..=14).rev() {
        s = add(Dd(1.0, 0.0), scale(mul(s, u), 1.0 / n as f64));
    }
    for _ in 0..10 {
        s = mul(s, s);
    }
    // 2^k in two steps, to stay within the range of doubles.
    let h = (k / 2.0).trunc();
    let p1 = f64::from_bits(((h as i64 + 1023) as u64) << 52);
    let p2 = f64::from_bits((((k - h) as i64 + 1023) as u64) << 52);
    scale(scale(s, p1), p2)
}

fn div(a: Dd, b: Dd) -> Dd {
    let q1 = a.0 / b.0;
    let r = add(a, mul(Dd(-q1, 0.0), b));
    let q2 = r.0 / b.0;
    let r = add(r, mul(Dd(-q2, 0.0), b));
    two_sum(q1, q2 + r.0 / b.0)
}

/// ln(x) to about 2^-100 relative, for x positive and finite: x = 2^e m with m in
/// [0.7, 1.42), ln m = 2 atanh(s) with s = (m - 1)/(m + 1), |s| < 0.18, by its series.
fn ln_dd(x: f64) -> Dd {
    let (x, e0) = if x < f64::MIN_POSITIVE {
        (x * 2f64.powi(64), -64)
    } else {
        (x, 0)
    };
    let bits = x.to_bits();
    let mut e = ((bits >> 52) as i64) - 1023 + e0;
    let mut m = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = div(Dd(m - 1.0, 0.0), two_sum(m, 1.0));
    let s2 = mul(s, s);
    let mut sum = Dd(0.0, 0.0);
    for n in (0..30).rev() {
        sum = add(Dd(1.0 / (2 * n + 1) as f64, 0.0), mul(sum, s2));
        // 1/(2n+1) is rounded: add its error
        let exact = div(Dd(1.0, 0.0), Dd((2 * n + 1) as f64, 0.0));
        sum = add(sum, Dd(exact.1, 0.0));
    }
    add(mul(Dd(e as f64, 0.0), LN2), scale(mul(s, sum), 2.0))
}

/// |v - x^y| in units of the last place of x^y, x^y from the double-double reference.
fn ulp_error(v: f64, x: f64, y: f64) -> f64 {
    let r = exp_dd(mul(Dd(y, 0.0), ln_dd(x)));
    let ulp = f64::from_bits(r.0.abs().to_bits() & 0x7ff0_0000_0000_0000) * f64::EPSILON;
    ((v - r.0) - r.1).abs() / ulp
}

// ---------------------------------------------------------------- random inputs

/// Draws n inputs from `gen`; asserts |pow - libm::pow| <= 1 ulp and, where the two
/// differ, the error of pow against the reference below 0.52 ulp. Returns the fraction of
/// inputs that differ from libm::pow and the largest error found.
fn check(n: usize, seed: u64, mut gen: impl FnMut(&mut Rng) -> (f64, f64)) -> (f64, f64) {
    let mut rng = Rng(seed);
    let mut differ = 0;
    let mut worst: f64 = 0.0;
    for _ in 0..n {
        let (x, y) = gen(&mut rng);
        let (a, b) = (pow(x, y), libm::pow(x, y));
        if a.to_bits() != b.to_bits() {
            differ += 1;
            assert!(
                ulps_apart(a, b) <= 1,
                "pow({x:e}, {y:e}) = {a:e}, libm {b:e}"
            );
            let err = ulp_error(a, x, y);
            worst = worst.max(err);
            assert!(err < 0.52, "pow({x:e}, {y:e}) = {a:e}: {err} ulp");
        }
    }
    (differ as f64 / n as f64, worst)
}

#[test]
fn typical_inputs_within_an_ulp_of_libm_and_half_an_ulp_of_the_reference() {
    // The controller's: x in [1e-6, 1e3], y in [0.05, 2] and in [-0.9, 0].
    let (d1, w1) = check(500_000, 0x1234_5678_9abc_def1, |r| {
        (r.log_range(1e-6, 1e3), r.range(0.05, 2.0))
    });
    let (d2, w2) = check(500_000, 0x0fed_cba9_8765_4321, |r| {
        (r.log_range(1e-6, 1e3), r.range(-0.9, 0.0))
    });
    println!("differ from libm::pow: {d1:.4}, {d2:.4}; worst error {w1:.4}, {w2:.4} ulp");
    assert!(d1 < 0.15 && d2 < 0.15);
}

#[test]
fn wide_inputs_within_an_ulp_of_libm_and_half_an_ulp_of_the_reference() {
    // x over every binade, subnormals included, |y log x| up to 750 (past the fast path).
    let (d, w) = check(300_000, 0x5555_aaaa_3333_cccc, |r| {
        let x = (r.range(-1074.0, 1023.9) * std::f64::consts::LN_2).exp();
        let t = r.range(-750.0, 750.0) * r.unit().powi(2);
        (x, t / x.ln())
    });
    println!("differ from libm::pow: {d:.4}; worst error {w:.4} ulp");
}

#[test]
fn near_one_within_half_an_ulp_of_the_reference() {
    // x within 2^-40 .. 2^-4 of 1, y log x in [-690, 700]. libm::pow is off by hundreds
    // of ulp for |y| > 2^31 there: only the reference judges.
    let mut rng = Rng(0x0123_4567_89ab_cdef);
    let mut worst: f64 = 0.0;
    for _ in 0..20_000 {
        let d = rng.range(-1.0, 1.0) * (-rng.range(4.0, 40.0)).exp2();
        let x = 1.0 + d;
        let y = rng.range(-690.0, 700.0) / x.ln();
        let a = pow(x, y);
        let err = ulp_error(a, x, y);
        worst = worst.max(err);
        assert!(err < 0.52, "pow({x:e}, {y:e}) = {a:e}: {err} ulp");
    }
    println!("worst error {worst:.4} ulp");
}

#[test]
fn any_bits_no_panic_and_close_to_libm() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for _ in 0..200_000 {
        let (x, y) = (f64::from_bits(rng.next()), f64::from_bits(rng.next()));
        let (a, b) = (pow(x, y), libm::pow(x, y));
        assert!(
            a.to_bits() == b.to_bits()
                || (a.is_nan() && b.is_nan())
                || (a - b).abs() <= 1e-12 * b.abs(),
            "pow({x:e}, {y:e}) = {a:e}, libm {b:e}"
        );
    }
}

// ---------------------------------------------------------------- exact cases

#[test]
fn exact_results() {
    assert_eq!(pow(4.0, 0.5), 2.0);
    assert_eq!(pow(9.0, 0.5), 3.0);
    assert_eq!(pow(2.0, 10.0), 1024.0);
    assert_eq!(pow(10.0, 2.0), 100.0);
    assert_eq!(pow(10.0, -2.0), 0.01);
    assert_eq!(pow(8.0, 1.0 / 3.0), 2.0);
    assert_eq!(pow(0.25, -0.5), 2.0);
    for k in -1000..1000 {
        let p = f64::from_bits(((k + 1023) as u64) << 52);
        assert_eq!(pow(2.0, k as f64), p, "2^{k}");
        assert_eq!(pow(p, 1.0), p);
    }
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    for _ in 0..100_000 {
        let x = rng.log_range(1e-300, 1e300);
        assert_eq!(pow(x, 1.0), x, "{x:e}");
        assert_eq!(pow(x, 0.0), 1.0);
        assert_eq!(pow(x, -0.0), 1.0);
        // x with at most 26 bits: x^2 is exact
        let s = f64::from_bits(x.to_bits() & !((1 << 27) - 1));
        if (s * s).is_normal() && (s * s) < 1e300 {
            assert_eq!(pow(s, 2.0), s * s, "{s:e}");
        }
        let y = f64::from_bits(rng.next());
        assert_eq!(pow(1.0, y), 1.0, "1^{y:e}");
    }
    for y in [1e300, -1e300, 9.9e305, f64::MAX, f64::INFINITY, f64::NAN] {
        assert_eq!(pow(1.0, y), 1.0);
    }
}

#[test]
fn fallback_cases_are_libm_bit_for_bit() {
    let xs = [
        0.0,
        -0.0,
        -1.0,
        -2.0,
        -0.5,
        -1e-310,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MIN_POSITIVE,
        5e-324,
        1.0,
        2.0,
        10.0,
        0.1,
        1e300,
    ];
    let ys = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        2.0,
        3.0,
        -3.0,
        0.5,
        -0.5,
        1e10,
        -1e10,
        400.0,
        -400.0,
        1e300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for x in xs {
        for y in ys {
            let (a, b) = (pow(x, y), libm::pow(x, y));
            // Inside the fast path (e.g. 2^-1): close; outside: the same bits.
            if a.to_bits() != b.to_bits() {
                assert!(
                    ulps_apart(a, b) <= 1,
                    "pow({x:e}, {y:e}) = {a:e}, libm {b:e}"
                );
                assert!(ulp_error(a, x, y) < 0.52);
            }
        }
    }
    // Overflow, underflow and the subnormal results just past the fast path.
    for (x, y) in [
        (10.0, 400.0),
        (10.0, -400.0),
        (2.0, 1023.9),
        (2.0, -1020.0),
        (2.0, -1074.0),
        (0.5, 1100.0),
        (-2.0, 3.0),
        (-2.0, 0.5),
        (-8.0, -1.0 / 3.0),
    ] {
        assert_eq!(
            pow(x, y).to_bits(),
            libm::pow(x, y).to_bits(),
            "pow({x:e}, {y:e})"
        );
    }
}
