"""Generates :mod:`mm_description.closed_form`: the reduced model's M_bar, C_bar, G_bar (eq. 9-11) in closed form.

Run ``python -m mm_description.closed_form_gen`` to regenerate the committed module (a test proves it equals
the output). Needs sympy; the generated module needs only numpy.

The derivation is the one Pinocchio's algorithms evaluate, written once in sympy over the kinematic tree of the
URDF (joint kinds, parents, axes) with every inertial and geometric quantity a symbol:

    M_8 = sum_b J_b^T Y_b J_b + diag(armature),   C_8 = sum_b J_b^T (Y_b J_b_dot + B_b J_b),
    G_8 = sum_b J_b^T Y_b (-a_g),   M_bar = Q^T M_8 Q,   C_bar = Q^T C_8 Q,   G_bar = Q^T G_8,

in the chassis frame with the chassis at the origin and the wheels at angle 0 (the terms depend on neither,
see :mod:`mm_description.dynamics`); J_b is body b's spatial Jacobian (linear, angular), J_b_dot's column of
joint j is v_j x S_j, Y_b the spatial inertia and B_b = (1/2) (v_b x* Y_b - Y_b v_b x + (Y_b v_b) x-bar*) the
factor of Pinocchio's ``computeCoriolisMatrix`` (Echeandia and Wensing 2021). A parameter that is zero in the
paper's robot for structural reasons (a placement on an axis, an off-diagonal inertia) is left out; the
generated module refuses a robot where it is not zero. h_bar = C_bar nu + G_bar, which the forward dynamics
needs, is the Newton-Euler sum J_b^T (Y_b a_b + v_b x* Y_b v_b - Y_b a_g) (fewer terms than C_bar nu).

Each entry is then expanded into a polynomial in the cosines and sines of q1, q2, q3 (s^2 = 1 - c^2 applied) and
in nu, whose coefficients depend on the parameters alone: the generated module computes them once per batch
and a state costs a handful of array operations (a gather of monomials and one weighted sum per group).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mm_description.batch_dynamics import layout

OUT = Path(__file__).with_name("closed_form.py")


def _skew(v):  # noqa: ANN001, ANN202 - sympy matrices
    import sympy as sp  # noqa: PLC0415

    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _crm(v):  # noqa: ANN001, ANN202
    import sympy as sp  # noqa: PLC0415

    out = sp.zeros(6, 6)
    out[:3, :3] = _skew(v[3:, 0])
    out[:3, 3:] = _skew(v[:3, 0])
    out[3:, 3:] = _skew(v[3:, 0])
    return out


def _force_cross(f):  # noqa: ANN001, ANN202
    import sympy as sp  # noqa: PLC0415

    out = sp.zeros(6, 6)
    out[:3, 3:] = -_skew(f[:3, 0])
    out[3:, :3] = -_skew(f[:3, 0])
    out[3:, 3:] = -_skew(f[3:, 0])
    return out


def _rotation(axis: tuple[float, float, float], c, s):  # noqa: ANN001, ANN202
    import sympy as sp  # noqa: PLC0415

    K = _skew(sp.Matrix([sp.Integer(int(round(a))) for a in axis]))
    return sp.eye(3) + s * K + (1 - c) * (K * K)


def derive():  # noqa: ANN201
    """(inputs, outputs): the sympy symbols and the expressions of M_bar (5x5), C_bar (5x5), G_bar (5,) and
    h_bar = C_bar nu + G_bar (5,), the last by the recursive Newton-Euler sum J_b^T (Y_b a_b + v_b x* Y_b v_b - Y_b a_g)
    (fewer operations than C_bar nu)."""
    import sympy as sp  # noqa: PLC0415

    lay = layout()
    P = {name: (sp.Symbol(name) if name in lay.free else sp.Integer(0)) for name in lay.names}
    c = sp.symbols("c1:4")
    s = sp.symbols("s1:4")
    nu = sp.Matrix(sp.symbols("nu0:5"))
    nb, nv = len(lay.tree), lay.nv
    R: list = [None] * nb
    p: list = [None] * nb
    S = sp.zeros(6, nv)
    for j, joint in enumerate(lay.tree):
        p0 = sp.Matrix([P[f"b{j}.p{k}"] for k in range(3)])
        Rj = sp.eye(3) if joint.arm_index is None else _rotation(joint.axis, c[joint.arm_index], s[joint.arm_index])
        if joint.parent >= 0:
            R[j], p[j] = R[joint.parent] * Rj, p[joint.parent] + R[joint.parent] * p0
        else:
            R[j], p[j] = Rj, p0
        if joint.kind == "planar":
            iv = joint.iv
            S[:3, iv] = R[j][:, 0]
            S[:3, iv + 1] = R[j][:, 1]
            ez = R[j][:, 2]
            S[:3, iv + 2] = p[j].cross(ez)
            S[3:, iv + 2] = ez
        else:
            a = R[j] * sp.Matrix([sp.Integer(int(round(v))) for v in joint.axis])
            S[:3, joint.iv] = p[j].cross(a)
            S[3:, joint.iv] = a
    d, r, L = sp.Symbol("d"), sp.Symbol("r"), sp.Symbol("L")
    Q = sp.zeros(nv, 5)
    Q[lay.iv_base, 0], Q[lay.iv_base + 1, 1], Q[lay.iv_base + 2, 1] = 1, d, 1
    for idx, sign in zip(lay.iv_wheels, (1, -1)):
        Q[idx, 0], Q[idx, 1] = 1 / r, sign * L / r
    for k, idx in enumerate(lay.iv_arm):
        Q[idx, 2 + k] = 1
    nu8 = Q * nu
    v: list = [None] * nb
    Sdot = sp.zeros(6, nv)
    for j, joint in enumerate(lay.tree):
        cols = [k for k in range(nv) if k in joint.columns]
        own = sp.zeros(6, 1)
        for k in cols:
            own += S[:, k] * nu8[k]
        v[j] = own if joint.parent < 0 else v[joint.parent] + own
        X = _crm(v[j])
        for k in cols:
            Sdot[:, k] = X * S[:, k]
    M_bar = sp.zeros(5, 5)
    C_bar = sp.zeros(5, 5)
    G_bar = sp.zeros(5, 1)
    h_bar = sp.zeros(5, 1)
    a_g = sp.Matrix([0, 0, sp.Float(-lay.gravity, 17), 0, 0, 0])  # -gravity: RNEA starts from a_0 = -g
    for b in range(nb):
        m = P[f"b{b}.m"]
        lever = sp.Matrix([P[f"b{b}.c{k}"] for k in range(3)])
        I_loc = sp.Matrix([[P[f"b{b}.I{min(i, k)}{max(i, k)}"] for k in range(3)] for i in range(3)])
        com = p[b] + R[b] * lever
        I_c = R[b] * I_loc * R[b].T
        cx = _skew(com)
        Y = sp.zeros(6, 6)
        Y[:3, :3] = m * sp.eye(3)
        Y[:3, 3:] = -m * cx
        Y[3:, :3] = m * cx
        Y[3:, 3:] = I_c - m * cx * cx
        support = lay.support[b]
        JQ = sp.zeros(6, 5)
        JdQ = sp.zeros(6, 5)
        for j in support:
            for k in lay.tree[j].columns:
                JQ += S[:, k] * Q[k, :]
                JdQ += Sdot[:, k] * Q[k, :]
        h = Y * v[b]
        B = sp.Rational(1, 2) * (-_crm(v[b]).T * Y - Y * _crm(v[b]) + _force_cross(h))
        YJ = Y * JQ
        M_bar += JQ.T * YJ
        C_bar += JQ.T * (Y * JdQ + B * JQ)
        G_bar += YJ.T * a_g
        h_bar += JQ.T * (Y * (JdQ * nu + a_g) - _crm(v[b]).T * h)  # RNEA: Y a + v x* Y v
    A = sp.diag(*[P[f"armature{k}"] for k in range(nv)])
    M_bar += Q.T * A * Q
    return (P, c, s, nu), (M_bar, C_bar, G_bar, h_bar)


def _expanded(expr, variables):  # noqa: ANN001, ANN202
    """The terms (trig exponents (6,), nu exponents (5,), coefficient) of `expr` as a polynomial in `variables`."""
    import sympy as sp  # noqa: PLC0415

    poly = sp.Poly(sp.expand(expr), *variables)
    # s^2 = 1 - c^2 on each angle: fewer monomials (and sums such as m L^2 (c^2 + s^2) folded exactly).
    out: dict[tuple[tuple[int, ...], tuple[int, ...]], object] = {}
    for m, coeff in poly.terms():
        partial = {m[:6]: coeff}
        for i in range(3):
            step: dict[tuple[int, ...], object] = {}
            for t, k in partial.items():
                a, b = t[2 * i], t[2 * i + 1]
                for j in range(b // 2 + 1):  # (1 - c^2)^(b // 2) = sum_j binom(b//2, j) (-c^2)^j
                    t2 = list(t)
                    t2[2 * i], t2[2 * i + 1] = a + 2 * j, b % 2
                    key = tuple(t2)
                    step[key] = step.get(key, 0) + k * sp.binomial(b // 2, j) * (-1) ** j
            partial = step
        for t, k in partial.items():
            out[(t, m[6:])] = out.get((t, m[6:]), 0) + k
    return [(t, u, sp.expand(k)) for (t, u), k in out.items() if sp.expand(k) != 0]


def _group(name: str, terms: list, trig: list, printer) -> tuple[list[str], list[str], list[str]]:  # noqa: ANN001
    """Code of one group of outputs sum_p W[k, p] T_p(q_r) U_p(nu) (`terms`: each output's :func:`_expanded`;
    `trig`: every group's trigonometric monomials, in TRIG's order): its tables (module constants), the lines of
    constants() that fill W_<name> (k, p, N), and the per-state line that computes <name> (k, N)."""
    pairs = sorted({(t, u) for ts in terms for t, u, _ in ts})
    index = {pair: i for i, pair in enumerate(pairs)}
    t_index = {t: i for i, t in enumerate(trig)}
    tables = [f"{name.upper()}_T = numpy.array({list(t_index[t] for t, _ in pairs)!r})",
              f"{name.upper()}_U = numpy.array({list(_U_ORDER.index(u) for _, u in pairs)!r})"]
    fill = [f"    W_{name} = numpy.zeros(({len(terms)}, {len(pairs)}, N))"]
    for k, ts in enumerate(terms):
        for t, u, coeff in ts:
            fill.append(f"    W_{name}[{k}, {index[(t, u)]}] = {printer.doprint(coeff)}")
    state = [f"    {name} = contract(W_{name}, T[{name.upper()}_T] * U[{name.upper()}_U])"]
    return tables, fill, state


#: The products of nu the outputs contain (exponents over nu0..nu4), degree 0 to 2.
_U_ORDER = [(0, 0, 0, 0, 0)] + [tuple(int(k == i) for k in range(5)) for i in range(5)] + [
    tuple(int(k == i) + int(k == j) for k in range(5)) for i in range(5) for j in range(i, 5)]


def generate() -> str:
    """The text of :mod:`mm_description.closed_form`."""
    import sympy as sp  # noqa: PLC0415
    from sympy.printing.numpy import NumPyPrinter  # noqa: PLC0415

    lay = layout()
    (P, c, s, nu), (M_bar, C_bar, G_bar, h_bar) = derive()
    m_items = [(i, k) for i in range(5) for k in range(i, 5)]
    printer = NumPyPrinter({"fully_qualified_modules": True})
    subs = {sym: sp.Symbol(_ident(str(sym))) for sym in P.values() if isinstance(sym, sp.Symbol)}
    variables = [c[0], s[0], c[1], s[1], c[2], s[2], *nu]
    groups = {
        "M": [M_bar[i, k].xreplace(subs) for i, k in m_items],
        "C": [C_bar[i, k].xreplace(subs) for i in range(5) for k in range(5)],
        "G": [G_bar[i].xreplace(subs) for i in range(5)],
        "h": [h_bar[i].xreplace(subs) for i in range(5)],
    }
    expanded = {name: [_expanded(e, variables) for e in exprs] for name, exprs in groups.items()}
    trig = sorted({t for terms in expanded.values() for ts in terms for t, _, _ in ts})
    a_max = max(max(t[0], t[2], t[4]) for t in trig)
    b_max = max(max(t[1], t[3], t[5]) for t in trig)
    tables = [f"TRIG = numpy.array({[list(t) for t in trig]!r}).T.copy()",
              f"M_INDEX = numpy.array({[m_items.index((min(i, k), max(i, k))) for i in range(5) for k in range(5)]!r})"]
    fill, state = [], {}
    for name, terms in expanded.items():
        t, f, st = _group(name, terms, trig, printer)
        tables += t
        fill += f
        state[name] = st
    used = set().union(*(e.free_symbols for exprs in groups.values() for e in exprs))
    unpack = [f"    {_ident(n)} = P[{i}]" for i, n in enumerate(lay.names) if sp.Symbol(_ident(n)) in used]
    names = ", ".join(repr(n) for n in lay.names)
    free = ", ".join(repr(n) for n in sorted(lay.free))
    text = [
        '"""The reduced model M_bar, C_bar, G_bar (eq. 9-11) in closed form, over a batch. Generated by',
        "mm_description.closed_form_gen from the URDF's kinematic tree; do not edit by hand.",
        "",
        "Each entry is a polynomial in the cosines and sines of q1, q2, q3 and in nu = [v, w, q_r_dot], expanded:",
        "sum_p W[p] T_p(q_r) U_p(nu), the coefficients W functions of the parameters alone (constants(), once per",
        "batch), so that a state costs a few array operations (each sum in a fixed order:",
        "mm_description.batch_kernels.contract). Batch axis last. Inputs: `P` (len(PARAMETERS), N)",
        "the parameters of each sample (:func:`mm_description.batch_dynamics.parameters`), `K` = constants(P),",
        "`c`, `s` (3, N) the cosines and sines of q1, q2, q3, `nu` (5, N).",
        '"""',
        "",
        "# ruff: noqa",
        "import numpy",
        "",
        "from mm_description.batch_kernels import contract",
        "",
        f"PARAMETERS = ({names},)",
        f"FREE = frozenset(({free},))",
        f"TREE = {lay.signature()!r}",
        f"U_ORDER = {tuple(_U_ORDER)!r}",
        *tables,
        "",
        "",
        "def constants(P):",
        '    """The coefficients W of each group (M, C, G, h) for the parameters `P`."""',
        "    N = P.shape[1]",
        *unpack,
        *fill,
        "    return {'M': W_M, 'C': W_C, 'G': W_G, 'h': W_h}",
        "",
        "",
        "def _powers(c, s):",
        f'    """c^a s^b of each angle for a <= {a_max}, b <= {b_max}: (3, {a_max + 1}, {b_max + 1}, N)."""',
        f"    out = numpy.empty((3, {a_max + 1}, {b_max + 1}, c.shape[1]))",
        "    out[:, 0, 0] = 1.0",
        f"    for a in range(1, {a_max + 1}):",
        "        out[:, a, 0] = out[:, a - 1, 0] * c",
        f"    for b in range(1, {b_max + 1}):",
        "        out[:, :, b] = out[:, :, b - 1] * s[:, None]",
        "    return out",
        "",
        "",
        "def _trig(B, m):",
        '    """The trigonometric monomials (exponents m (6, n) of c1, s1, c2, s2, c3, s3) from the powers `B`."""',
        "    return B[0, m[0], m[1]] * B[1, m[2], m[3]] * B[2, m[4], m[5]]",
        "",
        "",
        "def _nu(nu):",
        '    """The products of nu in U_ORDER: (21, N)."""',
        "    one = numpy.ones((1, nu.shape[1]))",
        "    pairs = [nu[i] * nu[j] for i in range(5) for j in range(i, 5)]",
        "    return numpy.concatenate((one, nu, numpy.array(pairs)))",
        "",
        "",
        "def reduced_terms(P, K, c, s, nu):",
        '    """([M_bar, C_bar] (5, 10, N), G_bar (5, N)) [kg, kg m, kg m^2; N s, N m s; N, N m]."""',
        "    T, U = _trig(_powers(c, s), TRIG), _nu(nu)",
        "    W_M, W_C, W_G = K['M'], K['C'], K['G']",
        *state["M"], *state["C"], *state["G"],
        "    return numpy.concatenate((M[M_INDEX].reshape(5, 5, -1), C.reshape(5, 5, -1)), axis=1), G",
        "",
        "",
        "def mass_and_bias(P, K, c, s, nu):",
        '    """(M_bar (5, 5, N), h_bar = C_bar nu + G_bar (5, N)): what the forward dynamics needs."""',
        "    T, U = _trig(_powers(c, s), TRIG), _nu(nu)",
        "    W_M, W_h = K['M'], K['h']",
        *state["M"], *state["h"],
        "    return M[M_INDEX].reshape(5, 5, -1), h",
        "",
    ]
    return "\n".join(text)


def _ident(name: str) -> str:
    return "p_" + name.replace(".", "_")


def reproducible_text() -> str:
    """:func:`generate` in a fresh interpreter with PYTHONHASHSEED=0: sympy's cse depends on the order of hashed
    sets, so the same text needs the same hash seed."""
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    done = subprocess.run([sys.executable, "-m", "mm_description.closed_form_gen", "--print"], env=env, check=True,
                          capture_output=True, text=True)
    return done.stdout


def main(argv: list[str]) -> int:
    if argv == ["--print"]:
        sys.stdout.write(generate())
        return 0
    text = reproducible_text()
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
