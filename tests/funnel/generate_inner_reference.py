#!/usr/bin/env python3
"""Independent reference for the M-problem's inner problem (docs/theory.md § M-problem).

Solves the *unreduced* problem  min ||Delta||_2  s.t.  E Delta a = g  as an SDP with CVXOPT
(min t s.t. [t I, Delta; Delta^T, t I] >= 0, E Delta a = g) on random instances, with tight
tolerances, and writes the instances and optima to data/inner_reference.json.  The C++ test
(mproblem_reference_test.cc) checks the closed form ||E^+ g|| / ||a|| against these optima to 1e-8
relative.  Run with Debian's python (it has cvxopt): /usr/bin/python3 generate_inner_reference.py
Instances: E is nx x nw, a in R^nh, g in R^nx, with (nx, nw, nh) in {(2,4,3), (3,5,4), (6,12,12)}
(the last has the paper's E, F shapes); seed 20261212.
"""
import json
import os
import random

from cvxopt import matrix, solvers, spmatrix  # noqa: F401

solvers.options.update({"show_progress": False, "abstol": 1e-11, "reltol": 1e-11, "feastol": 1e-11,
                        "maxiters": 200, "refinement": 3})


def solve(E, a, g):
    nx, nw, nh = len(E), len(E[0]), len(a)
    n = nw * nh + 1  # Delta (row-major), then t
    size = nw + nh
    # G x + s = h with s = vec([tI, Delta; Delta^T, tI]) >= 0:  G = -d vec(M)/dx, h = 0.
    G = [[0.0] * n for _ in range(size * size)]
    def idx(r, c):
        return c * size + r  # column-major vec
    for i in range(size):
        G[idx(i, i)][n - 1] = -1.0
    for i in range(nw):
        for j in range(nh):
            v = i * nh + j
            G[idx(i, nw + j)][v] = -1.0
            G[idx(nw + j, i)][v] = -1.0
    Gm = matrix([[G[r][c] for r in range(size * size)] for c in range(n)])
    h = matrix([0.0] * (size * size))
    # E Delta a = g:  sum_{i,j} E[r][i] Delta[i][j] a[j] = g[r]
    A = [[0.0] * n for _ in range(nx)]
    for r in range(nx):
        for i in range(nw):
            for j in range(nh):
                A[r][i * nh + j] = E[r][i] * a[j]
    Am = matrix([[A[r][c] for r in range(nx)] for c in range(n)])
    b = matrix(g)
    c = matrix([0.0] * (n - 1) + [1.0])
    sol = solvers.sdp(c, Gs=[Gm], hs=[matrix(h, (size, size))], A=Am, b=b)
    assert sol["status"] == "optimal", sol["status"]
    return sol["x"][n - 1]


def main():
    rng = random.Random(20261212)
    cases = []
    for (nx, nw, nh) in [(2, 4, 3), (3, 5, 4), (6, 12, 12)]:
        for _ in range(3):
            if nw == 12:
                E = [[0.0] * 12 for _ in range(6)]
                for k in range(3):
                    E[k][k] = 1.0
                for blk in range(1, 4):
                    for k in range(3):
                        E[3 + k][3 * blk + k] = 1.0
            else:
                E = [[rng.uniform(-1, 1) for _ in range(nw)] for _ in range(nx)]
            a = [rng.uniform(-1, 1) for _ in range(nh)]
            g = [rng.uniform(-1, 1) for _ in range(nx)]
            cases.append({"E": E, "a": a, "g": g, "optimum": solve(E, a, g)})
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "inner_reference.json")
    with open(out, "w") as f:
        json.dump({"generator": "generate_inner_reference.py (CVXOPT, tolerances 1e-11)", "cases": cases}, f, indent=1)
    print(f"wrote {len(cases)} cases to {out}")


if __name__ == "__main__":
    main()
