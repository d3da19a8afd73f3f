"""The batched engine's small reductions, each summed in one fixed order per sample (pure: no ROS).

numpy's ``einsum`` and stacked ``matmul`` pick their loop (and so the order of a sum's terms) from the
operands' shapes and strides: a sample's result then changes in its last bits with the size of its batch, and
a study's table with the number of workers. Here every sum runs over its terms in index order for each sample
alone, so a sample gives the same bits in a batch of 1 or of 1,000 (src/mm_bringup/test/test_study_batch.py).

:func:`contract`, the closed form's inner product (mm_description.closed_form), :func:`mass_and_rhs` and
:func:`reduced_terms`, the whole closed form of the forward dynamics' M_bar and right-hand side and of the laws'
M_bar, C_bar, G_bar in one call each, :func:`cholesky_solve`, the 5x5 solve, and :func:`rk4_step`, a whole RK4
step of the batched plant, are compiled with numba on first use when it is importable (``MM_NUMBA=0`` turns it
off); each numpy fallback does the same operations in the same order, so both give the same numbers
(src/mm_description/test/test_batch_kernels.py). :func:`mat_vec` has at most five terms per entry: numpy, whose
per-call cost at that size is below a compiled call's.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from functools import lru_cache
from types import FunctionType, ModuleType

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _contract_numpy(W: Array, X: Array) -> Array:
    out = W[:, 0, :] * X[0]
    for p in range(1, W.shape[1]):
        out = out + W[:, p, :] * X[p]
    return out


def _contract_loops(W: Array, X: Array, out: Array) -> None:
    """The compiled kernel's body: out[k, n] = sum_p W[k, p, n] X[p, n], p in order, the first term alone; the
    inner loop runs along the batch axis (contiguous, vectorized), each sample's sum still term by term."""
    K, P, N = W.shape
    for k in range(K):
        for n in range(N):
            out[k, n] = W[k, 0, n] * X[0, n]
        for p in range(1, P):
            for n in range(N):
                out[k, n] = out[k, n] + W[k, p, n] * X[p, n]


def _compiled(body: Callable[..., None], **kernels: Callable[..., None]) -> Callable[..., None] | None:
    """`body` compiled by numba (loaded on first use: the node processes, which never call a kernel, do not load
    it), or None when numba is not importable or ``MM_NUMBA=0``. `kernels`: compiled kernels that `body` calls by
    these global names (in Python it calls their bodies)."""
    if os.environ.get("MM_NUMBA", "1") == "0":
        return None
    try:
        import numba  # noqa: PLC0415
    except ImportError:
        return None
    if kernels:
        body = FunctionType(body.__code__, {**body.__globals__, **kernels}, body.__name__)
    # No fastmath: no reassociation and no fused multiply-add, so the compiled arithmetic is numpy's, bit for bit;
    # the numpy error model: a division by zero gives inf or NaN, as numpy's does, instead of raising.
    return numba.njit(cache=True, nogil=True, error_model="numpy")(body)


@lru_cache(maxsize=1)
def compiled_contract() -> Callable[[Array, Array, Array], None] | None:
    """The compiled contraction kernel, or None (:func:`_compiled`)."""
    return _compiled(_contract_loops)


@lru_cache(maxsize=1)
def compiled_cholesky() -> Callable[[Array, Array, Array], None] | None:
    """The compiled Cholesky kernel, or None (:func:`_compiled`)."""
    return _compiled(_cholesky_loops)


def contract(W: Array, X: Array) -> Array:
    """(K, N): out[k, n] = sum over p of W[k, p, n] X[p, n] for W (K, P, N) and X (P, N), batch axis last, summed
    over p in index order for each sample alone (``einsum('kpn,pn->kn')`` with a fixed order)."""
    W = np.asarray(W, dtype=float)
    X = np.asarray(X, dtype=float)
    if W.ndim != 3 or X.shape != W.shape[1:]:
        raise ValueError(f"contract: W (K, P, N) and X (P, N); got {W.shape} and {X.shape}")
    if W.shape[1] == 0:
        return np.zeros((W.shape[0], W.shape[2]))
    kernel = compiled_contract()
    if kernel is None:
        return _contract_numpy(W, X)
    out = np.empty((W.shape[0], W.shape[2]))
    kernel(W, X, out)
    return out


def mat_vec(A: Array, x: Array) -> Array:
    """A x over a batch: A (N, m, n) or one (m, n) for every sample, x (N, n) -> (N, m), each entry's n terms
    added in index order for each sample alone (stacked ``matmul`` with a fixed order)."""
    out = A[..., 0] * x[:, 0, None]
    for j in range(1, x.shape[1]):
        out = out + A[..., j] * x[:, j, None]
    return out


def _cholesky_numpy(A: Array, b: Array) -> Array:
    n = A.shape[0]
    L: list[list[Array]] = [[np.empty(0)] * n for _ in range(n)]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k]
        L[j][j] = np.sqrt(d)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            e = A[i, j]
            for k in range(j):
                e = e - L[i][k] * L[j][k]
            L[i][j] = e * inv
    y: list[Array] = []
    for i in range(n):
        e = b[i]
        for k in range(i):
            e = e - L[i][k] * y[k]
        y.append(e / L[i][i])
    x: list[Array] = [np.empty(0)] * n
    for i in reversed(range(n)):
        e = y[i]
        for k in range(i + 1, n):
            e = e - L[k][i] * x[k]
        x[i] = e / L[i][i]
    return np.array(x)


def _cholesky_loops(A: Array, b: Array, x: Array) -> None:
    """The compiled kernel's body: :func:`_cholesky_numpy`'s operations, in its order, each over the batch axis
    (innermost, so that the loops vectorize; each sample's arithmetic is its own)."""
    n, N = b.shape
    L = np.empty((n, n, N))
    y = np.empty((n, N))
    inv = np.empty(N)
    for j in range(n):
        diag = L[j, j]
        a_jj = A[j, j]
        for s in range(N):
            diag[s] = a_jj[s]
        for k in range(j):
            l_jk = L[j, k]
            for s in range(N):
                diag[s] = diag[s] - l_jk[s] * l_jk[s]
        for s in range(N):
            diag[s] = np.sqrt(diag[s])
            inv[s] = 1.0 / diag[s]
        for i in range(j + 1, n):
            e = L[i, j]
            a_ij = A[i, j]
            for s in range(N):
                e[s] = a_ij[s]
            for k in range(j):
                l_ik, l_jk = L[i, k], L[j, k]
                for s in range(N):
                    e[s] = e[s] - l_ik[s] * l_jk[s]
            for s in range(N):
                e[s] = e[s] * inv[s]
    for i in range(n):
        e = y[i]
        b_i = b[i]
        for s in range(N):
            e[s] = b_i[s]
        for k in range(i):
            l_ik, y_k = L[i, k], y[k]
            for s in range(N):
                e[s] = e[s] - l_ik[s] * y_k[s]
        l_ii = L[i, i]
        for s in range(N):
            e[s] = e[s] / l_ii[s]
    for i in range(n - 1, -1, -1):
        e = x[i]
        y_i = y[i]
        for s in range(N):
            e[s] = y_i[s]
        for k in range(i + 1, n):
            l_ki, x_k = L[k, i], x[k]
            for s in range(N):
                e[s] = e[s] - l_ki[s] * x_k[s]
        l_ii = L[i, i]
        for s in range(N):
            e[s] = e[s] / l_ii[s]


def _monomials_loops(TRIG: Array, c: Array, s: Array, nu: Array) -> tuple[Array, Array]:
    """The closed form's monomials (T (n_trig, N), U (21, N)): the trigonometric ones from the arm angles'
    cosines `c` and sines `s` (closed_form._powers, _trig) and 1, nu, nu_i nu_j for i <= j (closed_form._nu), in
    their order, batch axis innermost (each row's indices read before its loop over the batch, so that the loop
    vectorizes)."""
    N, n_nu = c.shape[1], nu.shape[0]
    T, U = np.empty((TRIG.shape[1], N)), np.empty((1 + n_nu * (n_nu + 3) // 2, N))
    B = np.empty((3, 3, 2, N))  # c^a s^b of each angle
    for j in range(3):
        for n in range(N):
            B[j, 0, 0, n] = 1.0
    for a in range(1, 3):
        for j in range(3):
            prev, row, cj = B[j, a - 1, 0], B[j, a, 0], c[j]
            for n in range(N):
                row[n] = prev[n] * cj[n]
    for j in range(3):
        for a in range(3):
            prev, row, sj = B[j, a, 0], B[j, a, 1], s[j]
            for n in range(N):
                row[n] = prev[n] * sj[n]
    for m in range(TRIG.shape[1]):
        b0, b1, b2 = B[0, TRIG[0, m], TRIG[1, m]], B[1, TRIG[2, m], TRIG[3, m]], B[2, TRIG[4, m], TRIG[5, m]]
        row = T[m]
        for n in range(N):
            row[n] = b0[n] * b1[n] * b2[n]
    for n in range(N):
        U[0, n] = 1.0
    for i in range(n_nu):
        row, nu_i = U[1 + i], nu[i]
        for n in range(N):
            row[n] = nu_i[n]
    k = 1 + n_nu
    for i in range(n_nu):
        for j in range(i, n_nu):
            row, nu_i, nu_j = U[k], nu[i], nu[j]
            for n in range(N):
                row[n] = nu_i[n] * nu_j[n]
            k += 1
    return T, U


def _polynomial_loops(W: Array, t_index: Array, u_index: Array, T: Array, U: Array, out: Array) -> None:
    """out (K, N) = sum_p W[:, p] T[t_index[p]] U[u_index[p]] (the closed form's ``contract(W, T[..] * U[..])``)."""
    N = T.shape[1]
    X = np.empty((t_index.shape[0], N))
    for p in range(t_index.shape[0]):
        row, t, u = X[p], T[t_index[p]], U[u_index[p]]
        for n in range(N):
            row[n] = t[n] * u[n]
    _contract_loops(W, X, out)


def _mass_and_rhs_loops(W_M: Array, M_T: Array, M_U: Array, M_INDEX: Array, W_h: Array, H_T: Array, H_U: Array,
                        TRIG: Array, c: Array, s: Array, nu: Array, E_T: Array, tau: Array, A: Array,
                        b: Array) -> None:
    """The compiled kernel of :func:`mass_and_rhs`: the closed form's ``mass_and_bias`` (mm_description.closed_form)
    and ``BatchModel.tau_bar``, their operations in their order, batch axis innermost."""
    N = c.shape[1]
    T, U = _monomials_loops(TRIG, c, s, nu)
    M, h = np.empty((W_M.shape[0], N)), np.empty((W_h.shape[0], N))
    _polynomial_loops(W_M, M_T, M_U, T, U, M)
    _polynomial_loops(W_h, H_T, H_U, T, U, h)
    size = b.shape[0]
    for i in range(size):
        for j in range(size):
            row, m_row = A[i, j], M[M_INDEX[i * size + j]]
            for n in range(N):
                row[n] = m_row[n]
    wheels = E_T.shape[1]
    for i in range(wheels):  # S_f^T B tau: E^T tau_v on the platform rows (mat_vec), tau_r on the arm's
        row, h_i = b[i], h[i]
        for n in range(N):
            row[n] = (E_T[n, i, 0] * tau[0, n] + E_T[n, i, 1] * tau[1, n]) - h_i[n]
    for i in range(wheels, size):
        row, h_i, tau_i = b[i], h[i], tau[i]
        for n in range(N):
            row[n] = tau_i[n] - h_i[n]


def _reduced_terms_loops(W_M: Array, M_T: Array, M_U: Array, M_INDEX: Array, W_C: Array, C_T: Array, C_U: Array,
                         W_G: Array, G_T: Array, G_U: Array, TRIG: Array, c: Array, s: Array, nu: Array,
                         M_C: Array, G: Array) -> None:
    """The compiled kernel of :func:`reduced_terms`: the closed form's ``reduced_terms``, its operations in its
    order, batch axis innermost."""
    N = c.shape[1]
    T, U = _monomials_loops(TRIG, c, s, nu)
    M, C = np.empty((W_M.shape[0], N)), np.empty((W_C.shape[0], N))
    _polynomial_loops(W_M, M_T, M_U, T, U, M)
    _polynomial_loops(W_C, C_T, C_U, T, U, C)
    _polynomial_loops(W_G, G_T, G_U, T, U, G)
    size = G.shape[0]
    for i in range(size):
        for j in range(size):
            row, m_row, c_row = M_C[i, j], M[M_INDEX[i * size + j]], C[i * size + j]
            for n in range(N):
                row[n] = m_row[n]
            row = M_C[i, size + j]
            for n in range(N):
                row[n] = c_row[n]


@lru_cache(maxsize=1)
def _compiled_parts() -> dict[str, Callable[..., None]] | None:
    """The compiled monomials and polynomials the closed form's kernels call, or None (:func:`_compiled`)."""
    contract_kernel = compiled_contract()
    if contract_kernel is None:
        return None
    return {"_monomials_loops": _compiled(_monomials_loops),
            "_polynomial_loops": _compiled(_polynomial_loops, _contract_loops=contract_kernel)}


@lru_cache(maxsize=1)
def compiled_mass_and_rhs() -> Callable[..., None] | None:
    """The compiled kernel of :func:`mass_and_rhs`, or None (:func:`_compiled`)."""
    parts = _compiled_parts()
    return None if parts is None else _compiled(_mass_and_rhs_loops, **parts)


@lru_cache(maxsize=1)
def compiled_reduced_terms() -> Callable[..., None] | None:
    """The compiled kernel of :func:`reduced_terms`, or None (:func:`_compiled`)."""
    parts = _compiled_parts()
    return None if parts is None else _compiled(_reduced_terms_loops, **parts)


def reduced_terms(closed_form: ModuleType, K: Mapping[str, Array], c: Array, s: Array,
                  nu: Array) -> tuple[Array, Array] | None:
    """([M_bar, C_bar] (5, 10, N), G_bar (5, N)) by the compiled kernel in one call, or None when it is not
    compiled; the arguments as :func:`mass_and_rhs`. The same numbers as ``closed_form.reduced_terms`` bit for bit
    (src/mm_description/test/test_batch_kernels.py)."""
    kernel = compiled_reduced_terms()
    if kernel is None:
        return None
    N = c.shape[1]
    M_C, G = np.empty((5, 10, N)), np.empty((5, N))
    kernel(K["M"], closed_form.M_T, closed_form.M_U, closed_form.M_INDEX, K["C"], closed_form.C_T, closed_form.C_U,
           K["G"], closed_form.G_T, closed_form.G_U, closed_form.TRIG, c, s, nu, M_C, G)
    return M_C, G


def mass_and_rhs(closed_form: ModuleType, K: Mapping[str, Array], c: Array, s: Array, nu: Array, E_T: Array,
                 tau: Array) -> tuple[Array, Array] | None:
    """(M_bar (5, 5, N), S_f^T B tau - h_bar (5, N)) of the forward dynamics, by the compiled kernel in one call, or
    None when it is not compiled. `closed_form`: the generated module (its index arrays), `K` its constants(P);
    `c`, `s` (3, N) the arm angles' cosines and sines, `nu` (5, N), `E_T` (N, 2, 2) the wheel rows of Q
    transposed, `tau` (5, N) [N m]. The same numbers as ``closed_form.mass_and_bias`` and ``BatchModel.tau_bar``
    bit for bit (src/mm_description/test/test_batch_kernels.py)."""
    kernel = compiled_mass_and_rhs()
    if kernel is None:
        return None
    N = c.shape[1]
    A, b = np.empty((5, 5, N)), np.empty((5, N))
    kernel(K["M"], closed_form.M_T, closed_form.M_U, closed_form.M_INDEX, K["h"], closed_form.H_T, closed_form.H_U,
           closed_form.TRIG, c, s, nu, E_T, tau, A, b)
    return A, b


def _rk4_loops(W_M: Array, M_T: Array, M_U: Array, M_INDEX: Array, W_h: Array, H_T: Array, H_U: Array, TRIG: Array,
               E_T: Array, d: Array, inv_r: Array, L_r: Array, q: Array, nu: Array, theta: Array, tau: Array, h: float,
               q_out: Array, nu_out: Array, theta_out: Array) -> None:
    """The compiled kernel of :func:`rk4_step`: the batched plant's classical RK4 step (mm_sim.batched_plant), its
    operations in its order, batch axis innermost; the stages' accelerations by :func:`_mass_and_rhs_loops` and
    :func:`_cholesky_loops`."""
    N = q.shape[1]
    kq = np.empty((4, 6, N))
    knu = np.empty((4, 5, N))
    kth = np.empty((4, 2, N))
    qs, nus = np.empty((6, N)), np.empty((5, N))
    c, s = np.empty((3, N)), np.empty((3, N))
    A, b = np.empty((5, 5, N)), np.empty((5, N))
    half_h = 0.5 * h
    for stage in range(4):
        if stage == 0:
            for i in range(6):
                for n in range(N):
                    qs[i, n] = q[i, n]
            for i in range(5):
                for n in range(N):
                    nus[i, n] = nu[i, n]
        else:
            step = h if stage == 3 else half_h
            for i in range(6):
                row, q_i, k_i = qs[i], q[i], kq[stage - 1, i]
                for n in range(N):
                    row[n] = q_i[n] + step * k_i[n]
            for i in range(5):
                row, nu_i, k_i = nus[i], nu[i], knu[stage - 1, i]
                for n in range(N):
                    row[n] = nu_i[n] + step * k_i[n]
        v, w = nus[0], nus[1]
        for n in range(N):  # q_dot = [S(phi) V, q_r_dot] (BatchModelPlant.q_dot)
            cp, sp = np.cos(qs[2, n]), np.sin(qs[2, n])
            kq[stage, 0, n] = cp * v[n] - d[n] * sp * w[n]
            kq[stage, 1, n] = sp * v[n] + d[n] * cp * w[n]
            kq[stage, 2, n] = w[n]
        for i in range(3):
            row, nu_i = kq[stage, 3 + i], nus[2 + i]
            for n in range(N):
                row[n] = nu_i[n]
            q_i, c_i, s_i = qs[3 + i], c[i], s[i]
            for n in range(N):
                c_i[n] = np.cos(q_i[n])
                s_i[n] = np.sin(q_i[n])
        _mass_and_rhs_loops(W_M, M_T, M_U, M_INDEX, W_h, H_T, H_U, TRIG, c, s, nus, E_T, tau, A, b)
        _cholesky_loops(A, b, knu[stage])
        for n in range(N):  # theta_dot = E V (BatchModelPlant.wheel_rates)
            kth[stage, 0, n] = inv_r[n] * v[n] + L_r[n] * w[n]
            kth[stage, 1, n] = inv_r[n] * v[n] - L_r[n] * w[n]
    sixth = h / 6.0
    for out, x, k, rows in ((q_out, q, kq, 6), (nu_out, nu, knu, 5), (theta_out, theta, kth, 2)):
        for i in range(rows):
            for n in range(N):
                out[i, n] = x[i, n] + sixth * (k[0, i, n] + 2.0 * k[1, i, n] + 2.0 * k[2, i, n] + k[3, i, n])


@lru_cache(maxsize=1)
def compiled_rk4() -> Callable[..., None] | None:
    """The compiled kernel of :func:`rk4_step`, or None (:func:`_compiled`); it calls the compiled kernels above."""
    fused, cholesky = compiled_mass_and_rhs(), compiled_cholesky()
    if fused is None or cholesky is None:
        return None
    return _compiled(_rk4_loops, _mass_and_rhs_loops=fused, _cholesky_loops=cholesky)


def rk4_step(closed_form: ModuleType, K: Mapping[str, Array], E_T: Array, d: Array, inv_r: Array, L_r: Array,
             q: Array, nu: Array, theta: Array, tau: Array, h: float) -> tuple[Array, Array, Array] | None:
    """One classical RK4 step of h [s] of the batched exact-model plant in one compiled call, or None when it is
    not compiled: (q (6, N), nu (5, N), theta (2, N)) after it from q, nu, theta (batch axis last) under the joint
    torques `tau` (5, N) [N m] held over the step. `d`, `inv_r`, `L_r` (N,): d [m], 1 / r [1/m], L / r; the rest as
    :func:`mass_and_rhs`. The same numbers as mm_sim.batched_plant's numpy step bit for bit
    (src/mm_sim/test/test_batched_plant.py)."""
    kernel = compiled_rk4()
    if kernel is None:
        return None
    out = np.empty_like(q), np.empty_like(nu), np.empty_like(theta)
    kernel(K["M"], closed_form.M_T, closed_form.M_U, closed_form.M_INDEX, K["h"], closed_form.H_T, closed_form.H_U,
           closed_form.TRIG, E_T, d, inv_r, L_r, q, nu, theta, tau, float(h), *out)
    return out


def cholesky_solve(A: Array, b: Array) -> Array:
    """x (n, N) with A x = b for symmetric positive definite A (n, n, N) and b (n, N), batch axis last, by Cholesky
    (the lower triangle of A is read); a sample whose A is not positive definite gets NaN alone."""
    kernel = compiled_cholesky()
    if kernel is None:
        with np.errstate(invalid="ignore", divide="ignore"):
            return _cholesky_numpy(A, b)
    x = np.empty(b.shape)
    kernel(np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(b, dtype=float), x)
    return x
