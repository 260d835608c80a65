//! x^y in plain IEEE double arithmetic, table-driven, with the same bits on every platform.
//!
//! Only +, -, *, comparisons and bit manipulation: no fma (x86_64 without FMA3 and most
//! 32-bit targets would need a slow software one), no platform libm, `core` only, no
//! allocation, no panics. Rust never contracts a * b + c into an fma, so each operation
//! below rounds once, as written, on every target with IEEE doubles (on x86, SSE2). The
//! same bits were checked on x86_64 Linux (baseline and `target-cpu=native`, debug and
//! release) and x86_64 Windows (mingw build under Wine).
//!
//! Method: x = 2^k z with z in [OFF, 2 OFF), OFF ~ 0.707; z's top 7 mantissa bits pick c
//! from a 128-entry table; log x = k ln2 + log c + log1p(r), r = z/c - 1 computed exactly
//! (|r| <= 2^-7), returned as hi + v + lo: hi = k ln2 + log c + r + q (q ~ -r^2/2 exact,
//! the error of the two sums kept in lo), v ~ r^3/3 and the rest of -r^2/2, lo the rest
//! of a degree-9 series; relative error about 2^-68. Then y log x = ehi + e1 + e2 with
//! ehi = yhi lhi exact (26-bit halves of y and hi), and exp(y log x) = 2^(n/128) exp(r'),
//! n ~ (y log x) 128/ln2, 2^(j/128) from a second 128-entry table, |r'| < 0.0029 in a
//! degree-5 polynomial. Tables and coefficients: tools/gen_pow_tables.py.
//!
//! Error: at most 0.506 ulp measured against the correctly rounded x^y (about 0.1 % of
//! the results are not correctly rounded); libm::pow, the fallback, reaches 0.82 ulp, and
//! hundreds of ulp for x within ~2^-20 of 1 with |y| > 2^31, which this path covers.
//!
//! Fast path (the boundary): x positive and finite, subnormals included (rescaled), any
//! y for which -700 < y log x < 708 (as estimated here, within 2^-22 relative), i.e.
//! results in about [2^-1009.9, 2^1021.4]. Below, scale * tmp in `exp_r` would be
//! subnormal and lose bits; above, 2^(n/128) would overflow. Everything else (x <= 0, x or
//! y NaN or infinite, x = 1 with |y| > 9e305, results near or past overflow or underflow)
//! returns `libm::pow(x, y)`, which also handles the IEEE special cases.

include!("pow_tables.rs");

/// Keeps the top 26 significant bits: the product of two such numbers is exact.
const SPLIT26: u64 = !((1 << 27) - 1);
const MIN_NORMAL: u64 = 0x0010_0000_0000_0000;
const INF: u64 = 0x7ff0_0000_0000_0000;
const TWO52: f64 = f64::from_bits(0x4330_0000_0000_0000);
/// The fast path's range of y log x in units of ln2/128 (see the module comment).
const KEST_MIN: f64 = EXP_MIN * INV_LN2_N;
const KEST_MAX: f64 = EXP_MAX * INV_LN2_N;

#[inline(always)]
fn split26(v: f64) -> f64 {
    f64::from_bits(v.to_bits() & SPLIT26)
}

/// The value unchanged, through an empty asm block LLVM cannot look into. Put where
/// independent sub-expressions join, it stops the SLP vectorizer from packing them into
/// 2-lane vectors tied by shuffles, which made this code 20 % slower on x86_64 (the
/// results are the same either way: each lane does the same IEEE operation). Check with
/// RUSTFLAGS="-C remark=slp-vectorizer" that no "SLP vectorized" note names this file.
#[inline(always)]
fn opaque(v: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        let mut v = v;
        // SAFETY: the template is a comment: no instruction, no memory, stack or flags.
        unsafe {
            core::arch::asm!(
                "/* {0} */",
                inout(xmm_reg) v,
                options(pure, nomem, nostack, preserves_flags)
            )
        };
        v
    }
    #[cfg(not(target_arch = "x86_64"))]
    v
}

/// x^y, error at most 0.506 ulp (measured) on the fast path (see the module comment),
/// `libm::pow` elsewhere.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    let mut ix = x.to_bits();
    if ix.wrapping_sub(MIN_NORMAL) >= INF - MIN_NORMAL {
        // Zero, negative, infinite, NaN or positive subnormal.
        if ix == 0 || ix >= MIN_NORMAL {
            return fallback(x, y);
        }
        // Subnormal: x 2^52 is normal; take 52 back from its exponent field (which may go
        // negative: `log_parts` reads it as a signed number).
        ix = (x * TWO52).to_bits().wrapping_sub(52 << 52);
    }
    let (hi, v, lo) = log_parts(ix);
    // n's estimate, early (before lo): off by less than 0.02 (|y lo| < 2^-22.9 |y log x|).
    // NaN for y NaN or infinite, and for x = 1 with y (128/ln2) overflowing.
    let kest = (hi + v) * (y * INV_LN2_N);
    if !(kest > KEST_MIN && kest < KEST_MAX) {
        return fallback(x, y);
    }
    // y log x = yhi lhi + (ylo lhi + y (hi - lhi + v)) + y lo: the first product exact
    // (26-bit halves), hi - lhi exact, the other terms below 2^-15 of the whole, their
    // rounding errors below 2^-68 of it.
    let yhi = split26(y);
    let ylo = y - yhi;
    let lhi = split26(hi);
    let ehi = yhi * lhi;
    let e1 = opaque(ylo * lhi) + y * ((hi - lhi) + v);
    let e2 = y * lo;
    exp_r(ehi, e1, e2, kest)
}

#[cold]
#[inline(never)]
fn fallback(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// log x = hi + v + lo for the bits ix of x = 2^k z (exponent field possibly negative),
/// with |v| < 2^-15.5 |hi| and |lo| < 2^-22.9 |hi|.
///
/// r = z invc - 1 is exact: invc has at most 8 bits and z = zhi + zlo with zhi = z rounded
/// to 21 bits, so a = zhi invc - 1 and b = zlo invc are exact, and so is their sum (a
/// multiple of 2^-60 below 2^-7). k LN2_HI + logc_hi is exact (multiples of 2^-43 below
/// 2^10). -r^2/2 = q + c with q = -a^2/2 exact (a has at most 22 bits) and c = -b (a +
/// r)/2: near x = 1 (invc = 1) rounding zhi to nearest gives |a| <= 2|r|, so c < 2^-20 |r|
/// and its rounding error is negligible; elsewhere |log x| > 2^-8 makes it so. The
/// generator checks |logc_hi| >= |r| where logc != 0, which makes the two sums below fast
/// two-sums (|t2| >= |q| then holds too).
#[inline(always)]
fn log_parts(ix: u64) -> (f64, f64, f64) {
    let tmp = ix.wrapping_sub(OFF);
    // Masked below 128: no bounds check.
    let e = LOG_TABLE[(tmp >> (52 - LOG_BITS)) as usize & ((1 << LOG_BITS) - 1)];
    let k = (tmp as i64) >> 52;
    let iz = ix.wrapping_sub((k as u64) << 52);
    let z = f64::from_bits(iz);
    // z rounded to nearest at 21 bits (see above)
    let zhi = f64::from_bits((iz + (1 << 31)) & !0xffff_ffff);
    let zlo = z - zhi;
    let a = zhi * e.invc - 1.0;
    let b = zlo * e.invc;
    let r = a + b;

    let kd = k as f64;
    let t1 = kd * LN2_HI + e.logc_hi;
    let t2 = t1 + r;
    let err2 = (t1 - t2) + r;
    let q = (-0.5 * a) * a;
    let hi = t2 + q;
    let err3 = opaque((t2 - hi) + q);

    // r^3/3 (LOG_P[0] ~ 1/3) + c
    let r2 = r * r;
    let v = opaque(r2 * (r * LOG_P[0])) + (-0.5 * b) * (a + r);
    // r^4 (P1 + ... + P6 r^5), the series' terms of degree 4 to 9.
    let r4 = r2 * r2;
    let pa = opaque(LOG_P[1] + r * LOG_P[2]);
    let pb = opaque(LOG_P[3] + r * LOG_P[4]);
    let pc = opaque(LOG_P[5] + r * LOG_P[6]);
    let p = (pa + r2 * pb) + r4 * pc;
    let lo = (opaque(kd * LN2_LO + e.logc_lo) + (err2 + err3)) + r4 * p;
    (hi, v, lo)
}

/// exp(ehi + e1 + e2) for KEST_MIN < kest < KEST_MAX, kest within 0.02 of (ehi + e1 +
/// e2) 128/ln2, |e1| + |e2| < 2^-15 |ehi|: a normal, finite double.
#[inline(always)]
fn exp_r(ehi: f64, e1: f64, e2: f64, kest: f64) -> f64 {
    // n = round(kest), |n| < 2^17, read from the low bits of kd.
    let kd = opaque(kest + SHIFT);
    let n = kd.to_bits().wrapping_sub(SHIFT.to_bits()) as i64;
    let kd = kd - SHIFT;
    // kd LN2_N_HI is exact (17 by 36 bits) and within a factor of 2 of ehi (or 0), so the
    // first difference is exact (when |n| = 1 only nearly: error below 2^-60).
    let r = ((ehi - kd * LN2_N_HI) + e1) - opaque(kd * LN2_N_LO - e2);
    // Masked below 128: no bounds check.
    let t = EXP_TABLE[n as usize & ((1 << EXP_BITS) - 1)];
    // 2^(n/128) up to the tail: 2^(j/128) with the exponent raised by n >> 7 (floor).
    let scale = f64::from_bits(t.bits.wrapping_add(((n >> EXP_BITS) as u64) << 52));
    let r2 = r * r;
    let r4 = r2 * r2;
    let qa = opaque(EXP_Q[0] + r * EXP_Q[1]);
    let qb = opaque(EXP_Q[2] + r * EXP_Q[3]);
    let tmp = (r + t.tail) + (r2 * qa + r4 * qb);
    scale + scale * tmp
}
