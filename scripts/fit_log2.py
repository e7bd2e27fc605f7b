#!/usr/bin/env python3
"""Coefficients of the sampler's integer logarithms (pcresample_shaders::log2).

The Efraimidis-Spirakis keys need log2(1 + t) for t in [0, 1) and
phi(v) = log2(-ln(1 - v) / v) for v in [0, 1/2), bit for bit the same on every device.
Each is cut into 4 equal pieces; on each piece a degree-6 polynomial in the piece's local
fraction s in [0, 1) interpolates the function at the Chebyshev nodes (close to the
minimax polynomial). The coefficients are rounded to units of 2^-30, and the constant term
is shifted by the mean error of the integer Horner evaluation (whose floors all round
down), so the errors are centred. Pure Python, no packages:

    python3 scripts/fit_log2.py          # prints the Rust arrays, the WGSL constants and
                                         # the worst error in units of 2^-30
"""
import math

SCALE = 30   # coefficients and results in units of 2^-SCALE
DEGREE = 6
PIECES = 4


def log2_1p(t):
    return math.log2(1.0 + t)


def phi(v):
    return 0.0 if v == 0.0 else math.log2(-math.log1p(-v) / v)


def chebyshev_fit(f, lo, hi):
    """Monomial coefficients in s of the interpolant of f(lo + (hi - lo) s)."""
    n = DEGREE + 1
    nodes = [(math.cos(math.pi * (k + 0.5) / n) + 1.0) / 2.0 for k in range(n)]
    rows = [[s**j for j in range(n)] + [f(lo + (hi - lo) * s)] for s in nodes]
    for i in range(n):  # Gauss-Jordan with partial pivoting
        p = max(range(i, n), key=lambda r: abs(rows[r][i]))
        rows[i], rows[p] = rows[p], rows[i]
        for r in range(n):
            if r != i:
                m = rows[r][i] / rows[i][i]
                rows[r] = [a - m * b for a, b in zip(rows[r], rows[i])]
    return [rows[i][n] / rows[i][i] for i in range(n)]


def horner(c, s):
    """The kernels' evaluation: y = c_k + floor(y s / 2^32), exact in integers."""
    y = c[DEGREE]
    for k in range(DEGREE - 1, -1, -1):
        y = c[k] + ((y * s) >> 32)
    return y


def errors(f, lo, hi, pieces, samples=1 << 15):
    width = (hi - lo) / PIECES
    out = []
    for p, c in enumerate(pieces):
        for i in range(samples):
            s = (i << 17) | ((i * 2654435761) & 0x1FFFF)
            x = lo + width * (p + s / 2**32)
            out.append(horner(c, s) - f(x) * 2**SCALE)
    return out


def fit(f, lo, hi):
    width = (hi - lo) / PIECES
    pieces = []
    for p in range(PIECES):
        c = chebyshev_fit(f, lo + p * width, lo + (p + 1) * width)
        pieces.append([round(x * 2**SCALE) for x in c])
    e = errors(f, lo, hi, pieces)
    shift = round(sum(e) / len(e))
    for c in pieces:
        c[0] -= shift
    return pieces


def main():
    for name, wgsl, f, lo, hi in [
        ("LOG2_POLY", "L", log2_1p, 0.0, 1.0),
        ("PHI_POLY", "P", phi, 0.0, 0.5),
    ]:
        pieces = fit(f, lo, hi)
        worst = max(abs(e) for e in errors(f, lo, hi, pieces))
        print(f"// {name}: worst error {worst:.2f} units of 2^-{SCALE}")
        print(f"pub const {name}: [[i32; {PIECES}]; {DEGREE + 1}] = [")
        for k in range(DEGREE + 1):
            print("    [" + ", ".join(str(c[k]) for c in pieces) + "],")
        print("];")
        for k in range(DEGREE + 1):
            print(f"const {wgsl}{k} = vec4<i32>(" + ", ".join(str(c[k]) for c in pieces) + ");")


if __name__ == "__main__":
    main()
