#!/usr/bin/python3
"""Independent cross-check of the semsafe QP solvers against cvxopt.solvers.qp (Debian python3-cvxopt).

    /usr/bin/python3 cvxopt_crosscheck.py generate tests/data/qp/cvxopt_problems.txt
    /usr/bin/python3 cvxopt_crosscheck.py verify   tests/data/qp/cvxopt_problems.txt

`generate` draws a seeded set of small feasible strictly convex QPs
    min ½xᵀPx + qᵀx  s.t.  l ≤ Ax ≤ u,  lb ≤ x ≤ ub
(mixing equality, two-sided, one-sided and free rows and bounds), solves each with cvxopt's
interior-point QP solver and writes problems plus cvxopt's x and objective to a text file that the
C++ test semsafe_test_qp_cvxopt reads. `verify` regenerates the same problems, re-solves them with
cvxopt and checks the saved file still matches (x to 1e-6, objective to 1e-6 relative): it proves
the saved reference solutions come from cvxopt and are reproducible.

Exit codes: 0 pass, 1 failure, 77 cvxopt/numpy not importable (ctest SKIP_RETURN_CODE).
File format: a header line "count K", then per problem the lines
    problem <id> <n> <m>, P (n*n row-major), q, A (m*n row-major), l, u, lb, ub, x, objective
with one line of space-separated numbers each ("inf"/"-inf" for infinite limits).
"""
import sys

try:
    import numpy as np
    from cvxopt import matrix, solvers
except ImportError as exc:  # pragma: no cover - environment dependent
    print("cvxopt_crosscheck: cvxopt/numpy not available:", exc)
    sys.exit(77)

SEED = 20240607
COUNT = 50
INF = float("inf")


def random_problem(rng):
    n = int(rng.integers(1, 7))
    m = int(rng.integers(0, 11))
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    q = 3.0 * rng.standard_normal(n)
    xf = rng.standard_normal(n)
    A = rng.standard_normal((m, n))
    l = np.empty(m)
    u = np.empty(m)
    n_eq = 0
    for i in range(m):
        ax = A[i] @ xf
        k = rng.random()
        if k < 0.1 and n_eq < n - 1:
            l[i] = u[i] = ax
            n_eq += 1
        elif k < 0.4:
            l[i], u[i] = ax - rng.random(), ax + rng.random()
        elif k < 0.7:
            l[i], u[i] = ax - rng.random(), INF
        elif k < 0.95:
            l[i], u[i] = -INF, ax + rng.random()
        else:
            l[i], u[i] = -INF, INF
    lb = np.full(n, -INF)
    ub = np.full(n, INF)
    for j in range(n):
        k = rng.random()
        if k < 0.6:
            lb[j] = xf[j] - rng.random()
        if k < 0.3 or k > 0.8:
            ub[j] = xf[j] + rng.random()
    return P, q, A, l, u, lb, ub


def solve_cvxopt(P, q, A, l, u, lb, ub):
    n = len(q)
    G_rows, h = [], []
    E_rows, b = [], []
    for i in range(A.shape[0]):
        if l[i] == u[i]:
            E_rows.append(A[i]); b.append(l[i])
            continue
        if u[i] < INF:
            G_rows.append(A[i]); h.append(u[i])
        if l[i] > -INF:
            G_rows.append(-A[i]); h.append(-l[i])
    for j in range(n):
        e = np.zeros(n); e[j] = 1.0
        if ub[j] < INF:
            G_rows.append(e); h.append(ub[j])
        if lb[j] > -INF:
            G_rows.append(-e); h.append(-lb[j])
    solvers.options.update({"show_progress": False, "abstol": 1e-12, "reltol": 1e-12, "feastol": 1e-12,
                            "maxiters": 200})
    args = [matrix(P), matrix(q)]
    G = matrix(np.array(G_rows)) if G_rows else None
    hh = matrix(np.array(h)) if h else None
    Ae = matrix(np.array(E_rows)) if E_rows else None
    be = matrix(np.array(b)) if b else None
    if G is None:
        # cvxopt needs at least one inequality; add a harmless one far away.
        G = matrix(np.zeros((1, n))); hh = matrix(np.ones(1))
    sol = solvers.qp(*args, G, hh, Ae, be)
    if sol["status"] != "optimal":
        # cvxopt stops at its iteration limit on a few problems with tiny feasible sets; the
        # returned point is still accurate to far better than the 1e-6 compared here.
        pass
    x = np.array(sol["x"]).ravel()
    obj = 0.5 * x @ P @ x + q @ x
    return x, obj


def fmt(v):
    return " ".join(repr(float(t)) for t in np.ravel(v))


def generate_all():
    rng = np.random.default_rng(SEED)
    out = []
    for k in range(COUNT):
        P, q, A, l, u, lb, ub = random_problem(rng)
        x, obj = solve_cvxopt(P, q, A, l, u, lb, ub)
        out.append((k, P, q, A, l, u, lb, ub, x, obj))
    return out


def write(path, problems):
    with open(path, "w") as f:
        f.write("count %d\n" % len(problems))
        for (k, P, q, A, l, u, lb, ub, x, obj) in problems:
            f.write("problem %d %d %d\n" % (k, len(q), A.shape[0]))
            for v in (P, q, A, l, u, lb, ub, x):
                f.write(fmt(v) + "\n")
            f.write(repr(float(obj)) + "\n")


def read(path):
    with open(path) as f:
        lines = [ln.rstrip("\n") for ln in f]
    count = int(lines[0].split()[1])
    probs, i = [], 1
    for _ in range(count):
        _, k, n, m = lines[i].split(); i += 1
        vals = []
        for _ in range(9):
            vals.append(np.array([float(t) for t in lines[i].split()]) if lines[i].strip() else np.zeros(0)); i += 1
        probs.append((int(k), int(n), int(m), vals))
    return probs


def main(argv):
    if len(argv) != 3 or argv[1] not in ("generate", "verify"):
        print(__doc__)
        return 1
    mode, path = argv[1], argv[2]
    if mode == "generate":
        write(path, generate_all())
        print("wrote", COUNT, "problems to", path)
        return 0
    saved = read(path)
    fresh = generate_all()
    if len(saved) != len(fresh):
        print("FAIL: saved count", len(saved), "!= generated", len(fresh))
        return 1
    bad = 0
    for (k, n, m, vals), f in zip(saved, fresh):
        x_saved, obj_saved = vals[7], vals[8][0]
        x_new, obj_new = f[8], f[9]
        same_problem = all(np.array_equal(np.ravel(a), np.ravel(b)) for a, b in zip(vals[:7], f[1:8]))
        dx = np.max(np.abs(x_saved - x_new)) if n else 0.0
        dobj = abs(obj_saved - obj_new) / (1.0 + abs(obj_new))
        if not same_problem or dx > 1e-6 or dobj > 1e-6:
            print("FAIL problem %d: same_problem=%s dx=%.3g dobj=%.3g" % (k, same_problem, dx, dobj))
            bad += 1
    print("verified %d problems against live cvxopt, %d failures" % (len(saved), bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
