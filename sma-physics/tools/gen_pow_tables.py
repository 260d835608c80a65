#!/usr/bin/env python3
"""Writes sma-physics/src/pow_tables.rs: the tables and constants of src/pow.rs.

Python 3.11 standard library only; the output is deterministic, so

    python3 sma-physics/tools/gen_pow_tables.py && git diff --exit-code sma-physics/src/pow_tables.rs

checks the committed file. Every value is computed with exact rationals (fractions) or with
`decimal` at 80 digits and rounded once to the nearest double (CPython's int / int true
division is correctly rounded). The script also asserts the properties src/pow.rs relies
on (exact products and sums, fast-two-sum preconditions) and prints the polynomial bounds.

Log: x = 2^k z with z in [OFF, 2 OFF), OFF = 1 - 75/256. Entry i covers a sub-interval of
width 1/256 (z < 1) or 1/128 (z >= 1); invc ~ 1/c has at most 8 significant bits, so that
z*invc - 1 is a multiple of 2^-60 below 2^-7 in magnitude, hence a double, and pow.rs gets
it exactly without fma. The three entries within 2^-7 of 1 use invc = 1 (log c = 0), which
keeps log x accurate relative to itself near x = 1. log(1/invc) = logc_hi + logc_lo with
logc_hi a multiple of 2^-43, so k*LN2_HI + logc_hi is exact.

log1p(r) = r - r^2/2 + r^3 P(r) on |r| <= 2^-7, exp(r) - 1 = r + r^2 Q(r) on |r| <= R_EXP:
P and Q come from their Taylor series (60 and 40 terms, tails below 2^-400) economised
with Chebyshev polynomials (near-minimax). Printed for each: the economisation bound (the
sum of the dropped Chebyshev coefficients, rigorous before the coefficients are rounded to
doubles) and the error measured with the rounded coefficients, exactly, on a 4001-point
grid.

Exp: 2^(j/128) = EXP_TABLE[j].bits * (1 + EXP_TABLE[j].tail).
"""

import os
import sys
from decimal import Decimal, getcontext
from fractions import Fraction as F
from math import comb, factorial, log2
import struct

getcontext().prec = 80

LOG_BITS = 7
LOG_N = 1 << LOG_BITS
N_LOW = 75  # entries below 1 (width 1/256); the other 53 (width 1/128) are above
OFF = 1 - F(N_LOW, 256)
INVC_BITS = 8
R_LOG = F(1, 128)
LOGC_QUANTUM = F(1, 2**43)

EXP_BITS = 7
EXP_N = 1 << EXP_BITS
# |r| <= ln2/256 (rounding of n) + the error of n's estimate, which misses y lo
# (|lo| < 2^-22.9 |log x|, so < 2^-22.9 * 708 < 9.5e-5) + slack
R_EXP = F(29, 10000)
# The fast path's range of y log x: above EXP_MAX 2^(n/128) overflows; below EXP_MIN the
# product scale * tmp in pow.rs would be subnormal (absolute error 2^-1075 against a result
# ulp >= 2^-1062 at -700).
EXP_MIN = -700
EXP_MAX = 708

P_DEGREE = 6  # P(r) = c0 + ... + c6 r^6
Q_DEGREE = 3  # Q(r) = d0 + ... + d3 r^3


def bits(v: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", v))[0]


def dbl(q) -> float:
    """Nearest double (ties to even)."""
    return float(F(q))


def dec(q: F) -> Decimal:
    return Decimal(q.numerator) / Decimal(q.denominator)


def ln(q: F) -> F:
    return F(dec(q).ln())


LN2 = F(Decimal(2).ln())


def sig_bits(v: F) -> int:
    """Number of significant bits of a dyadic rational."""
    n, d = v.numerator, v.denominator
    assert d & (d - 1) == 0
    n = abs(n)
    while n % 2 == 0:
        n //= 2
    return n.bit_length()


def round_to_bits(v: F, b: int) -> F:
    """v rounded to b significant bits."""
    e = 0
    while abs(v) >= 2 ** (e + 1):
        e += 1
    while abs(v) < 2**e:
        e -= 1
    q = F(2) ** (e - b + 1)
    return round(v / q) * q


# ---------------------------------------------------------------- log table


def log_table():
    rows = []
    rmax_all = F(0)
    for i in range(LOG_N):
        if i < N_LOW:
            a, w = OFF + F(i, 256), F(1, 256)
        else:
            a, w = 1 + F(i - N_LOW, 128), F(1, 128)
        b = a + w
        unit = (1 - R_LOG) <= a and b <= (1 + R_LOG)
        if unit:
            invc = F(1)
        else:
            # the 8-bit neighbours of 2/(a+b); keep the one with the smallest max |r|
            centre = 2 / (a + b)
            best = None
            c0 = round_to_bits(centre, INVC_BITS)
            ulp = F(2) ** (-(INVC_BITS - 1)) if c0 >= 1 else F(2) ** (-INVC_BITS)
            for m in range(-3, 4):
                c = c0 + m * ulp
                if sig_bits(c) > INVC_BITS:
                    continue
                rm = max(abs(a * c - 1), abs(b * c - 1))
                if best is None or rm < best[0]:
                    best = (rm, c)
            invc = best[1]
            assert sig_bits(invc) <= INVC_BITS
        r_lo, r_hi = a * invc - 1, b * invc - 1  # r is increasing in z; r_hi is a supremum
        rmax = max(abs(r_lo), abs(r_hi))
        if unit:
            # r = z - 1 exactly (Sterbenz); |r| <= 2^-7
            assert abs(r_lo) <= R_LOG and abs(r_hi) <= R_LOG
        else:
            # z*invc is a multiple of 2^-60 (ulp z * ulp invc); |r| < 2^-7 makes r a double
            assert abs(r_lo) < R_LOG and abs(r_hi) <= R_LOG, (i, float(r_lo), float(r_hi))
        rmax_all = max(rmax_all, rmax)
        logc = -ln(invc)
        logc_hi = round(logc / LOGC_QUANTUM) * LOGC_QUANTUM
        logc_lo = dbl(logc - logc_hi)
        assert abs(logc_hi) < F(35, 100)
        if not unit:
            # fast two-sums in pow.rs: |t1| >= |r| and |t2| >= |r|^2/2 when k = 0
            assert abs(logc_hi) >= rmax, i
            assert abs(logc_hi) - rmax >= rmax * rmax, i
        else:
            assert logc_hi == 0 and logc_lo == 0
        rows.append((dbl(invc), dbl(logc_hi), logc_lo))
        assert F(dbl(invc)) == invc and F(dbl(logc_hi)) == logc_hi
    return rows, rmax_all


# ---------------------------------------------------------------- polynomials


def economise(a, r, degree):
    """a: power-series coefficients of f on [-r, r] (truncated far out). Returns the
    power coefficients of the degree-`degree` Chebyshev truncation and the sum of the
    dropped Chebyshev coefficients (the economisation bound)."""
    m = len(a) - 1
    b = [a[n] * r**n for n in range(m + 1)]  # in t = x / r
    cheb = [F(0)] * (m + 1)
    for n, bn in enumerate(b):
        # t^n = 2^(1-n) sum_k C(n,k) T_{n-2k}, the T_0 term halved
        for k in range(n // 2 + 1):
            c = F(comb(n, k), 2 ** (n - 1)) if n > 0 else F(1)
            if n > 0 and 2 * k == n:
                c /= 2
            cheb[n - 2 * k] += bn * c
    dropped = sum(abs(c) for c in cheb[degree + 1 :])
    # back to powers of t: T_0 = 1, T_1 = t, T_{j+1} = 2t T_j - T_{j-1}
    tp = [[F(1)], [F(0), F(1)]]
    for j in range(2, degree + 1):
        nxt = [F(0)] * (j + 1)
        for n, c in enumerate(tp[j - 1]):
            nxt[n + 1] += 2 * c
        for n, c in enumerate(tp[j - 2]):
            nxt[n] -= c
        tp.append(nxt)
    pt = [F(0)] * (degree + 1)
    for j in range(degree + 1):
        for n, c in enumerate(tp[j]):
            pt[n] += cheb[j] * c
    return [pt[n] / r**n for n in range(degree + 1)], dropped


def horner(c, x):
    s = F(0)
    for v in reversed(c):
        s = s * x + v
    return s


def measure(coeffs, exact, lo, hi, weight, npts=4000):
    """max |weight(x) * (poly(x) - exact(x))| on a grid of [lo, hi], exactly."""
    worst = F(0)
    for n in range(npts + 1):
        x = lo + (hi - lo) * F(n, npts)
        worst = max(worst, abs(weight(x) * (horner(coeffs, x) - exact(x))))
    return worst


def log_poly(r):
    terms = 60  # tail after r^59 is below r^60 < 2^-420
    a = [F((-1) ** n, n + 3) for n in range(terms)]
    c, dropped = economise(a, r, P_DEGREE)
    cd = [F(dbl(v)) for v in c]

    def exact(x):
        return horner(a, x)

    # relative error of log1p(r) = r - r^2/2 + r^3 P: |r^3 (P~ - P)| / |log1p r| <= ~|r^2 (P~ - P)|
    rel = measure(cd, exact, -r, r, lambda x: x * x / (1 - abs(x)))
    return [dbl(v) for v in c], dropped, rel


def exp_poly(r):
    terms = 40
    a = [F(1, factorial(n + 2)) for n in range(terms)]
    c, dropped = economise(a, r, Q_DEGREE)
    cd = [F(dbl(v)) for v in c]
    err = measure(cd, lambda x: horner(a, x), -r, r, lambda x: x * x)
    return [dbl(v) for v in c], dropped, err


# ---------------------------------------------------------------- exp table


def exp_table():
    rows = []
    for j in range(EXP_N):
        v = F((dec(F(j, EXP_N)) * dec(LN2)).exp())
        hi = dbl(v)
        tail = dbl((v - F(hi)) / F(hi))
        rows.append((bits(hi), tail))
    return rows


# ---------------------------------------------------------------- output


def hexbits(v: float) -> str:
    return f"0x{bits(v):016x}"


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "..", "src", "pow_tables.rs"
    )
    rows, rmax = log_table()
    pc, p_drop, p_rel = log_poly(R_LOG)
    qc, q_drop, q_abs = exp_poly(R_EXP)
    erows = exp_table()

    ln2_hi = round(LN2 / LOGC_QUANTUM) * LOGC_QUANTUM
    assert sig_bits(ln2_hi) <= 42  # k (11 bits) * LN2_HI is exact below 2^10
    ln2_lo = dbl(LN2 - ln2_hi)
    ln2n = LN2 / EXP_N
    ln2n_hi = round(ln2n * 2**43) / F(2**43)
    assert sig_bits(ln2n_hi) <= 36  # kd (< 2^17) * LN2_N_HI is exact
    ln2n_lo = dbl(ln2n - ln2n_hi)
    inv_ln2n = dbl(EXP_N / LN2)
    assert max(-EXP_MIN, EXP_MAX) * float(inv_ln2n) < 2**17

    print(f"log: max |r| = {float(rmax):.6g} (2^{log2(rmax):.3f})", file=sys.stderr)
    print(
        f"log1p poly: degree {P_DEGREE + 3}, economisation bound on P {float(p_drop):.3g}, "
        f"measured relative error of log1p after rounding 2^{log2(p_rel):.2f}",
        file=sys.stderr,
    )
    print(
        f"expm1 poly: degree {Q_DEGREE + 2}, economisation bound on Q {float(q_drop):.3g}, "
        f"measured absolute error of expm1 after rounding 2^{log2(q_abs):.2f}",
        file=sys.stderr,
    )

    L = []
    w = L.append
    w("// @generated by sma-physics/tools/gen_pow_tables.py: do not edit, regenerate.")
    w("// The tables and constants of src/pow.rs (included there); see the generator for")
    w("// how each value is defined and which properties it has.")
    w("")
    w("/// One sub-interval of the log reduction: invc ~ 1/c (at most 8 significant bits),")
    w("/// log(c) = -log(invc) = logc_hi + logc_lo, logc_hi a multiple of 2^-43.")
    w("#[derive(Clone, Copy)]")
    w("#[repr(C, align(32))]")
    w("struct LogEntry {")
    w("    invc: f64,")
    w("    logc_hi: f64,")
    w("    logc_lo: f64,")
    w("}")
    w("")
    w("const fn log_entry(invc: u64, logc_hi: u64, logc_lo: u64) -> LogEntry {")
    w("    LogEntry {")
    w("        invc: f64::from_bits(invc),")
    w("        logc_hi: f64::from_bits(logc_hi),")
    w("        logc_lo: f64::from_bits(logc_lo),")
    w("    }")
    w("}")
    w("")
    w("/// 2^(j/128) = f64::from_bits(bits) * (1 + tail).")
    w("#[derive(Clone, Copy)]")
    w("#[repr(C, align(16))]")
    w("struct ExpEntry {")
    w("    bits: u64,")
    w("    tail: f64,")
    w("}")
    w("")
    w("const fn exp_entry(bits: u64, tail: u64) -> ExpEntry {")
    w("    ExpEntry {")
    w("        bits,")
    w("        tail: f64::from_bits(tail),")
    w("    }")
    w("}")
    w("")
    w(f"const LOG_BITS: u32 = {LOG_BITS};")
    w(f"/// z = x / 2^k lies in [OFF, 2 OFF), OFF = 1 - {N_LOW}/256.")
    w(f"const OFF: u64 = {hexbits(dbl(OFF))};")
    w(f"/// ln 2 = LN2_HI + LN2_LO, LN2_HI a multiple of 2^-43 ({float(ln2_hi)!r}).")
    w(f"const LN2_HI: f64 = f64::from_bits({hexbits(dbl(ln2_hi))});")
    w(f"const LN2_LO: f64 = f64::from_bits({hexbits(ln2_lo)});")
    w(f"/// log1p(r) = r - r^2/2 + r^3 P(r) on |r| <= 2^-7: Taylor series economised to")
    w(f"/// degree {P_DEGREE} (relative error of log1p below 2^{log2(p_rel):.1f}).")
    w(f"const LOG_P: [f64; {P_DEGREE + 1}] = [")
    for v in pc:
        w(f"    f64::from_bits({hexbits(v)}), // {v!r}")
    w("];")
    w("")
    w(f"const EXP_BITS: u32 = {EXP_BITS};")
    w(f"/// The fast path's range of y log x (see src/pow.rs).")
    w(f"const EXP_MIN: f64 = {EXP_MIN}.0;")
    w(f"const EXP_MAX: f64 = {EXP_MAX}.0;")
    w(f"/// 128 / ln 2.")
    w(f"const INV_LN2_N: f64 = f64::from_bits({hexbits(inv_ln2n)});")
    w(f"/// ln 2 / 128 = LN2_N_HI + LN2_N_LO, LN2_N_HI a multiple of 2^-43.")
    w(f"const LN2_N_HI: f64 = f64::from_bits({hexbits(dbl(ln2n_hi))});")
    w(f"const LN2_N_LO: f64 = f64::from_bits({hexbits(ln2n_lo)});")
    w(f"/// 1.5 * 2^52: adding it rounds to an integer (ties to even).")
    w(f"const SHIFT: f64 = f64::from_bits({hexbits(1.5 * 2.0**52)});")
    w(f"/// exp(r) - 1 = r + r^2 Q(r) on |r| <= {float(R_EXP)}: Taylor series economised to")
    w(f"/// degree {Q_DEGREE} (absolute error below 2^{log2(q_abs):.1f}).")
    w(f"const EXP_Q: [f64; {Q_DEGREE + 1}] = [")
    for v in qc:
        w(f"    f64::from_bits({hexbits(v)}), // {v!r}")
    w("];")
    w("")
    w(f"static LOG_TABLE: [LogEntry; {LOG_N}] = [")
    for i, (invc, hi, lo) in enumerate(rows):
        w(f"    log_entry({hexbits(invc)}, {hexbits(hi)}, {hexbits(lo)}), // {i}: {invc!r}")
    w("];")
    w("")
    w(f"static EXP_TABLE: [ExpEntry; {EXP_N}] = [")
    for j, (b, tail) in enumerate(erows):
        w(f"    exp_entry(0x{b:016x}, {hexbits(tail)}), // {j}")
    w("];")
    text = "\n".join(L) + "\n"
    with open(out, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)


if __name__ == "__main__":
    main()
