"""The real-time path of :class:`~overactuated.allocation.Constrained`: DAQP.

Why DAQP: it is a dual active-set solver for small dense QPs (C, no heap
allocation per solve) with a persistent workspace (``daqp.Model``) that keeps the
previous working set, so a hot-started call costs 0-2 active-set changes and a few
microseconds from Python (``benchmarks/allocation.py`` compares it with the CVXPY
reference). An active-set answer is exact up to round-off: it solves the KKT system
of the final working set.

SLS (lexicographic) is done in *levels* (the priority groups, then the effort):

1. Exact attempt, one QP with a persistent model (the common case): minimise
   ``||W_u (u - u_p)||^2`` within the box subject to ``R u = r(v)``, where the rows
   ``R = V_r^T`` are an orthonormal basis of the row space of all levels' weighted
   rows ``T B`` (SVD, so rank-deficient ``B`` is handled) and ``r = S_r^{-1} U_r^T T v``.
   If it is feasible, every level is met on its reachable part and the answer is
   the lexicographic optimum (the part of ``T v`` outside the range of ``T B`` is
   a residual no ``u`` changes).
2. Otherwise (v not attainable), for a single level (no priorities), the common
   case, with persistent models (:meth:`DaqpSLS._saturated_single`):
   a. an epsilon-weighted WLS in residual form (``min ||r||^2 + eps ||W_u (u - u_p)||^2``,
      ``r = T B u - T v``, eps = 1e-6 relative) gives the bound multipliers; the
      actuators with a multiplier clearly away from zero are the *strictly
      saturated* ones (the level gradient ``B^T T^T r*`` is unique because the
      achieved moment of the level is unique, so they sit on that bound in every
      minimiser);
   b. with those fixed, the minimisers are exactly the u meeting the remaining
      actuators' least-squares conditions ``V_r^T u_W = S_r^{-1} U_r^T (T v - T B_S u_S)``
      (SVD of ``T B_W``), and the effort QP over them gives the answer; one model
      per strictly saturated set is cached (trajectories revisit the same sets);
   c. certificate: the equalities hold and the level objective at the answer is
      not above that of the epsilon solution (which is feasible, so the optimum is
      not above it either); otherwise, or with priorities:
   Level by level (:func:`lexicographic_levels`): for level k, with the
   levels above represented as fixed actuators plus orthonormal equality rows
   ``E u = e``, first try to meet it exactly as in 1.; if that QP is infeasible,
   solve the level's bounded least-squares problem (singular Hessian, DAQP's
   proximal iterations) only to read off the strictly saturated actuators, fix
   them, and meet the level's remaining least-squares conditions exactly as in
   1. Each step's rows come from an SVD, so the equality rows stay orthonormal.
3. Every answer is clipped to the box and verified (equalities, box, and the level
   objective against the proximal solution); a failed check makes
   :class:`~overactuated.allocation.Constrained` fall back to the CVXPY reference.

Shortcuts for demand trajectories (single level, position box; every one certified,
else the steps above run):

4. Kept working set (:meth:`DaqpSLS._explicit_solve`): after a DAQP answer, its working
   set (active bounds with sides; for a saturated answer also the strictly saturated
   set) is kept as the explicit KKT solution ``u = K z``, ``z = [v; 1; 1 + max|v|]``,
   together with certificate rows in the same product: the free actuators inside the
   box (with a margin covering round-off, so u needs no clipping), the multipliers of
   the active bounds with the right sign and, for a saturated set, the first-stage KKT
   conditions of 5. One matrix-vector product and a max over a Python list replace the
   DAQP call whenever the next demand has the same working set (most samples of a
   smooth trajectory); ``iterations`` then reads 0.
5. Warm saturated set (:meth:`DaqpSLS._warm_saturated`): after a saturated answer, the
   next call first solves only the effort stage with the same strictly saturated set
   and certifies it by the first-stage KKT conditions (gradient of the level pushing
   outward on that set, zero on the others), which make it the exact SLS answer.

WLS is a single strictly convex QP on a persistent model, written with a residual
variable so that its Hessian does not carry gamma (:class:`DaqpWLS`).
"""

from __future__ import annotations

import daqp
import numpy as np

_EQ = 5  # DAQP sense flag of an equality constraint
SETTINGS = {"primal_tol": 1e-11, "iter_limit": 1000}


class SolveFailed(Exception):
    """Internal: the fast path could not certify an answer (caller falls back)."""


def _orth_rows(G: np.ndarray, scale: float = 0.0, rtol: float = 1e-10):
    """Orthonormal row basis ``V_r^T`` of ``G`` and the map of its rhs, by SVD.

    Singular values below ``rtol * max(sigma_max, scale)`` count as zero; ``scale``
    is the size of the matrix ``G`` was projected from, so that round-off left by a
    projection is not mistaken for a direction.
    """
    if G.size == 0:
        return np.zeros((0, G.shape[1])), np.zeros((0, G.shape[0])), np.zeros((G.shape[0], G.shape[0]))
    U, s, Vt = np.linalg.svd(G, full_matrices=True)
    r = int(np.sum(s > rtol * max(s[0], scale))) if s.size and max(s[0], scale) > 0 else 0
    return Vt[:r], U[:, :r].T / s[:r, None], U[:, r:].T


def _qp(H, f, A, lo, hi, fixed, b_eq, *, prox=False):
    """One DAQP solve: bounds ``lo <= u <= hi`` (equalities where ``fixed``), ``A u = b_eq``."""
    m = H.shape[0]
    q = A.shape[0]
    bu = np.concatenate([hi, b_eq])
    bl = np.concatenate([lo, b_eq])
    sense = np.zeros(m + q, dtype=np.int32)
    sense[:m][fixed] = _EQ
    sense[m:] = _EQ
    kw = dict(SETTINGS)
    if prox:
        kw["eps_prox"] = 1e-3 * max(float(np.max(np.abs(np.diag(H)))), 1e-300)
    x, _, flag, info = daqp.solve(H, f, A if q else np.zeros((0, m)), bu, bl, sense, **kw)
    return np.asarray(x, dtype=float), int(flag), int(info["iterations"]), np.asarray(info["lam"])


class DaqpSLS:
    """Lexicographic (SLS, prioritised) allocation with DAQP (see the module docstring)."""

    def __init__(self, B, levels_T, Hu, up, fixed, held=None, upper=None):
        self.B = B
        n, m = B.shape
        self.levels_T = levels_T  # list of (rows_k x n) matrices: level k rows are T_k B, rhs T_k v
        self.levels_C = [T @ B for T in levels_T]
        self.Hu = Hu
        self.up = up
        self.f_u = -(Hu @ up)
        self.fixed = fixed
        T_all = np.vstack(levels_T)
        # Rows over the working actuators only: a stuck actuator adds a constant moment
        # (B_S u_S, moved to the right-hand side), not a direction.
        free = ~fixed
        TB = T_all @ B
        R_F, Mr, Mp = _orth_rows(TB[:, free], float(np.linalg.norm(TB, 2)))
        R = np.zeros((R_F.shape[0], m))
        R[:, free] = R_F
        held = np.zeros(m) if held is None else np.asarray(held, dtype=float)
        # Position limits (the warm route's box when there are no rate limits).
        self._pos_lo = held
        self._pos_hi = held if upper is None else np.asarray(upper, dtype=float)
        self._b_scale = 1e-300 + float(np.abs(B).sum(axis=1).max()
                                       * max(np.abs(self._pos_lo).max(), np.abs(self._pos_hi).max()))
        self.v_off = B[:, fixed] @ held[fixed]
        self.has_held = bool(np.any(self.v_off))
        self._box_lo = self._box_hi = None
        self.R = R
        self.M_rhs = Mr @ T_all
        self.M_perp = Mp @ T_all
        self.single = len(levels_T) == 1
        self._check_perp = not self.single and bool(self.M_perp.size)
        r = R.shape[0]
        self.r = r
        self._bu = np.zeros(m + r)
        self._bl = np.zeros(m + r)
        self._rhs = np.zeros(r)
        self._eq_tol2 = 1e-20
        # Stuck actuators plus the equality rows may leave no freedom: then skip the exact attempt.
        self.overdetermined = int(np.sum(fixed)) + r > m
        sense = np.zeros(m + r, dtype=np.int32)
        sense[:m][fixed] = _EQ
        sense[m:] = _EQ
        self._m = m
        self._model = None
        # Warm start of the saturated route (see :meth:`_warm_saturated`): the strictly
        # saturated set (and sides) of the last certified saturated answer, and its models.
        self._warm = None  # certificate/model entry of the last strictly saturated set
        self._explicit = None  # explicit solution of the last working set (see solve)
        self._exp_cache = {}
        self._explicit_ok = self.single and not self.overdetermined
        self._Hinv = np.linalg.inv(Hu)
        self._h_norm = float(np.linalg.norm(Hu, 2))
        self._warm_cache = {}
        # (x, B x - v as a list, max |v|, x certified inside the box) of the last warm or
        # explicit answer, so the caller need not recompute the residual for the status nor
        # re-test the box (it checks that it got this very x back).
        self.last_residual = None
        self._G = B.T @ (T_all.T @ T_all)  # level gradient map: g = G (B u - v), single level
        self._g_scale = float(np.abs(self._G).sum(axis=1).max() + np.linalg.norm(self._G, 2))
        if self.overdetermined:
            return
        # The model keeps pointers to these two buffers (DAQP's setup stores contiguous float
        # arrays without copying), so a call writes the right-hand side in place and only
        # needs ``update(bupper=...)`` to refresh DAQP's internal bounds.
        bu, bl = self._bu, self._bl
        bu[:m] = 1.0
        bl[:m] = -1.0
        self._bu_eq = bu[m:]
        self._bl_eq = bl[m:]
        self._res_buf = np.zeros(r)
        self._model = daqp.Model()
        flag = self._model.setup(Hu, self.f_u, R.copy() if r else np.zeros((0, m)), bu, bl, sense)
        if isinstance(flag, tuple):
            flag = flag[0]
        if flag < 0:
            raise SolveFailed(f"DAQP setup failed with exit flag {flag}")
        self._model.settings = SETTINGS
        self._hot = (self.M_rhs, self._bu_eq, self._model, self.R, self._res_buf, bu)

    def solve(self, v, lo, hi):
        """Return ``(u, iterations, exact_attempt_ok)``; raises SolveFailed.

        First the explicit solution of the last working set (:meth:`_explicit_solve`, no
        DAQP call), then DAQP (:meth:`_solve_daqp`), whose answer's working set is kept.
        """
        if self._explicit_ok and lo is self._pos_lo and hi is self._pos_hi:
            ent = self._explicit
            if ent is not None:
                out = self._explicit_solve(ent, v)
                if out is not None:
                    return out
            u, its, exact = self._solve_daqp(v, lo, hi)
            self._explicit = self._explicit_from(u, exact)
            return u, its, exact
        return self._solve_daqp(v, lo, hi)

    def _explicit_solve(self, ent, v):
        """The answer on a known working set, or None when its certificate fails.

        ``ent`` holds ``Y = K z`` with ``z = [v; 1; 1 + max|v|]``: rows ``u`` (the KKT
        solution of the working set, affine in v), ``B u - v``, then certificate rows
        that are all <= 0 exactly when u is the optimum: the free actuators within the
        box, the multipliers of the active bounds with the right sign and, for a
        saturated set, the first-stage KKT conditions of :meth:`_warm_saturated`.
        """
        z, big, Y, m, n, kind = ent
        vmax = max(map(abs, v.tolist()))
        z[:n] = v
        z[-1] = 1.0 + vmax
        big.dot(z, out=Y)
        yl = Y.tolist()
        if max(yl[m + n:]) > 0.0:
            self._explicit = None
            return None
        u = Y[:m].copy()
        self.last_residual = (u, yl[m:m + n], vmax, True)
        if kind:  # exact-attempt working set
            self._warm = None
            return u, 0, True
        return u, 0, False

    def _explicit_from(self, u, exact):
        """Explicit entry of the working set of a DAQP answer (cached), or None."""
        lo, hi = self._pos_lo, self._pos_hi
        tol = 1e-12 * (1.0 + hi - lo)
        at_hi = u >= hi - tol
        at_lo = (u <= lo + tol) & ~at_hi
        if exact:
            fixed = self.fixed
            key = (True, at_hi.tobytes(), at_lo.tobytes())
        elif self._warm is not None:
            w = self._warm
            fixed = w["fixed"]
            key = (False, w["strict"].tobytes(), w["upper_side"].tobytes(), at_hi.tobytes(), at_lo.tobytes())
        else:
            return None
        ent = self._exp_cache.get(key)
        if ent is None:
            act = (at_hi | at_lo) & ~fixed
            act_up = at_hi & act
            try:
                ent = self._build_explicit(exact, fixed, act, act_up, self._warm)
            except np.linalg.LinAlgError:
                ent = False
            if len(self._exp_cache) > 512:
                self._exp_cache.clear()
            self._exp_cache[key] = ent
        return ent or None

    def _build_explicit(self, exact, fixed, act, act_up, warm):
        """Build the product matrix of :meth:`_explicit_solve` for one working set."""
        B = self.B
        n, m = B.shape
        lo, hi = self._pos_lo, self._pos_hi
        nz = n + 2
        if exact:
            rows = self.R
            Ez_rhs = np.hstack([self.M_rhs, -(self.M_rhs @ self.v_off)[:, None]])
            ufix = lo  # stuck actuators: lower == upper
        else:
            rows = warm["rows"]
            Ez_rhs = np.hstack([warm["Mv"], -warm["c"][:, None]])
            ufix = np.where(warm["upper_side"], hi, lo)
        r = rows.shape[0]
        eq_idx = np.flatnonzero(fixed | act)
        E = np.vstack([rows, np.eye(m)[eq_idx]])
        vals = np.where(act_up, hi, np.where(act, lo, ufix))
        Ez = np.zeros((E.shape[0], nz))
        Ez[:r, :n + 1] = Ez_rhs
        Ez[r:, n] = vals[eq_idx]
        Hinv = self._Hinv
        if E.shape[0] > m:
            return False
        HE = Hinv @ E.T
        S = E @ HE
        # E must have full row rank (S positive definite, not nearly singular)
        ev = np.linalg.eigvalsh(S)
        if ev[0] <= 1e-10 * ev[-1]:
            return False
        Sinv = np.linalg.inv(S)
        # KKT of min 1/2 u'Hu + f'u s.t. E u = e:  u = -H^-1 (f + E' mu),  mu = -S^-1 (e + E H^-1 f)
        Kmu = -Sinv @ Ez
        Kmu[:, n] -= Sinv @ (E @ (Hinv @ self.f_u))
        Ku = -HE @ Kmu
        Ku[:, n] -= Hinv @ self.f_u
        # Actuators held on a bound read exactly that value (a row with only the constant).
        Ku[eq_idx] = 0.0
        Ku[eq_idx, n] = vals[eq_idx]
        Kres = B @ Ku
        Kres[:, :n] -= np.eye(n)
        free = np.flatnonzero(~(fixed | act))
        # Free actuators strictly inside by a margin that covers the rounding of the two
        # products (row i of u and its certificate row, |z_j| <= 1 + max|v|): the u returned
        # is then inside the box as computed, with no clipping.
        rowabs = np.abs(Ku).sum(axis=1)
        margin = 1e-14 * (1.0 + np.maximum(np.abs(lo), np.abs(hi))) + 20.0 * nz * np.finfo(float).eps * rowabs
        up_rows = Ku[free].copy()
        up_rows[:, n] -= hi[free]
        up_rows[:, -1] += margin[free]
        lo_rows = -Ku[free]
        lo_rows[:, n] += lo[free]
        lo_rows[:, -1] += margin[free]
        # L = f(u) + mu'(E u - e): an upper bound needs mu >= 0, a lower one mu <= 0
        tm = 1e-9 * self._h_norm * (1.0 + float(np.max(hi - lo)))
        act_idx = np.flatnonzero(act)
        pos = r + np.searchsorted(eq_idx, act_idx)
        sgn = np.where(act_up[act_idx], 1.0, -1.0)
        mu_rows = -sgn[:, None] * Kmu[pos]
        mu_rows[:, -1] -= tm
        cert = [up_rows, lo_rows, mu_rows]
        if not exact:
            # first-stage KKT on e = B u - v (see _warm_saturated): K e + col tol <= 0
            K, col = warm["K"], warm["col"]
            rows1 = K @ Kres
            rows1[:, -1] += col * 1e-9 * self._g_scale * (self._b_scale + 1.0)
            cert.append(rows1)
        cert = np.vstack(cert)
        if cert.shape[0] == 0:
            cert = np.r_[np.zeros(nz - 1), -1.0][None, :]
        big = np.ascontiguousarray(np.vstack([Ku, Kres, cert]))
        z = np.zeros(nz)
        z[n] = 1.0
        return (z, big, np.zeros(big.shape[0]), m, n, bool(exact))

    def _solve_daqp(self, v, lo, hi):
        """The DAQP routes (module docstring); raises SolveFailed."""
        if self._warm is not None:
            # The last demand was saturated: demands move smoothly, so the same strictly
            # saturated set most likely holds again; its answer is certified by the KKT
            # conditions of the first stage or discarded (then the cold route below runs).
            out = self._warm_saturated(v, lo, hi)
            if out is not None:
                return out
        if self.overdetermined:
            perp_ok = False
        elif self._check_perp:
            perp_ok = np.abs(self.M_perp @ (v - self.v_off)).max() <= 1e-12 * (1.0 + np.abs(v).max())
        else:
            perp_ok = True
        if perp_ok:
            M_rhs, rhs, model, R, res, bu = self._hot
            if lo is not self._box_lo or hi is not self._box_hi:
                # Without rate limits the box is the same arrays at every call: no copy.
                m = self._m
                bu[:m] = hi
                self._bl[:m] = lo
                self._box_lo, self._box_hi = lo, hi
            M_rhs.dot(v - self.v_off if self.has_held else v, out=rhs)
            # Only bupper is passed: the model reads both bounds from the buffers it was set up
            # with, and an equality row (sense 5) uses its upper bound (the equality check below
            # would catch a DAQP that read the stale lower one).
            model.update(bupper=bu)
            x, _, flag, info = model.solve()
            if flag == 1:
                # Verify the equalities before trusting the exit flag (sums of squares on Python
                # floats: a numpy dot of two tiny vectors costs more than the list round trip).
                R.dot(x, out=res)
                res -= rhs
                if sum([a * a for a in res.tolist()]) <= self._eq_tol2 * (
                        1.0 + sum([a * a for a in rhs.tolist()])):
                    self._warm = None
                    return x, info["iterations"], True
            elif flag != -1:
                raise SolveFailed(f"DAQP exit flag {flag}")
            its = info["iterations"]
            if self.single:
                try:
                    u, its2 = self._saturated_single(v, lo, hi)
                    return u, its + its2, False
                except SolveFailed:
                    pass  # the general level path below certifies or raises
        else:
            its = 0
        self._warm = None
        u, its2 = lexicographic_levels(self, v, lo, hi)
        return u, its + its2, False

    def _warm_entry(self, key):
        """Effort-stage model and certificate data for one (strict set, sides) key."""
        entry = self._warm_cache.get(key)
        if entry is not None:
            return entry
        m = self._m
        strict = np.frombuffer(key[0], dtype=bool).copy()
        upper_side = np.frombuffer(key[1], dtype=bool).copy()
        _, rows, rhs_map, C_fix, fixed, _, _ = self._final_model(strict)
        r = rows.shape[0]
        if int(np.sum(fixed)) + r > m:
            self._warm_cache[key] = False
            return False
        T = self.levels_T[0]
        W = ~fixed
        # The strict actuators sit on their bounds, at this side; stuck ones at their value.
        ufix = np.where(upper_side, self._pos_hi, self._pos_lo)
        bu = np.concatenate([np.where(strict, ufix, self._pos_hi), np.zeros(r)])
        bl = np.concatenate([np.where(strict, ufix, self._pos_lo), np.zeros(r)])
        sense = np.zeros(m + r, dtype=np.int32)
        sense[:m][fixed] = _EQ
        sense[m:] = _EQ
        model = daqp.Model()
        flag = model.setup(self.Hu, self.f_u, rows if r else np.zeros((0, m)), bu, bl, sense)
        flag = flag[0] if isinstance(flag, tuple) else flag
        if flag < 0:
            self._warm_cache[key] = False
            return False
        model.settings = SETTINGS
        # Certificate rows on e = B u - v: the level gradient is g = G e. Stage-1 KKT:
        # s_i g_i < -tol on the strict set (s = +1 at an upper bound: the gradient pushes
        # outward, so it is a strictly saturated actuator of every minimiser), |g_i| <= tol
        # on the working ones. With the last column multiplying tol: max(K [e; tol]) <= 0.
        G = self._G
        s = np.where(upper_side, 1.0, -1.0)
        S_idx = np.flatnonzero(strict)
        W_idx = np.flatnonzero(W)
        K = np.vstack([s[S_idx, None] * G[S_idx], G[W_idx], -G[W_idx]])
        col = np.concatenate([np.ones(S_idx.size), -np.ones(2 * W_idx.size)])
        if K.shape[0] == 0:  # pragma: no cover - S is never empty here
            self._warm_cache[key] = False
            return False
        n = self.B.shape[0]
        # One product gives both the residual and the certificate: with z = [x; v; 1; tol],
        # Y = [[B, -I, 0, 0], [K B, -K, 0, col]] z, Y[:n] = B x - v, Y[n:] = K (B x - v) + col tol.
        big = np.zeros((n + K.shape[0], m + n + 2))
        big[:n, :m] = self.B
        big[:n, m:m + n] = -np.eye(n)
        big[n:, :m] = K @ self.B
        big[n:, m:m + n] = -K
        big[n:, -1] = col
        z = np.zeros(m + n + 2)
        z[m + n] = 1.0
        Mv = rhs_map @ T
        c = rhs_map @ (C_fix @ ufix[fixed])
        # the right-hand side Mv v - c from the tail [v; 1; tol] of z
        Mvc = np.hstack([Mv, -c[:, None], np.zeros((r, 1))])
        entry = dict(model=model, bu=bu, bl=bl, bu_eq=bu[m:], Mv=Mv, Mvc=Mvc, rows=rows, c=c, K=K, col=col,
                     Mc=rhs_map @ C_fix, fixed=fixed, strict=strict,
                     upper_side=upper_side, big=big, Y=np.zeros(big.shape[0]), z=z, z_x=z[:m],
                     z_v=z[m:m + n], z_tail=z[m:], box=(self._pos_lo, self._pos_hi), n=n)
        entry["hot"] = (model, bu, entry["bu_eq"], Mvc, z, entry["z_v"], entry["z_x"], entry["z_tail"],
                        big, entry["Y"], n)
        if len(self._warm_cache) > 256:
            self._warm_cache.clear()
        self._warm_cache[key] = entry
        return entry

    def _warm_saturated(self, v, lo, hi):
        """Single-level SLS from the last strictly saturated set, or None if not certified.

        With the set S of strictly saturated actuators (and their sides) fixed, one QP
        gives the minimum effort over the u that meet the level's least-squares
        conditions on the others. Its answer x is the exact SLS answer when (a) x
        satisfies the first stage's KKT conditions, which makes it a least-squares
        minimiser, so ``a* = C x`` and the gradient ``g*`` is known, and (b) every
        actuator of S has ``g*_i`` strictly pushing outward, so it sits on that bound in
        every minimiser: the QP's feasible set is then exactly the set of minimisers.
        """
        entry = self._warm
        model, bu, rhs, Mvc, z, z_v, z_x, z_tail, big, Y, n = entry["hot"]
        z_v[:] = v
        box = entry["box"]
        if lo is box[0] and hi is box[1]:
            # rhs = Mv v - c in one product on the tail [v; 1; .] of z
            Mvc.dot(z_tail, out=rhs)
        else:
            m = self._m
            entry["Mv"].dot(v, out=rhs)
            ufix = np.where(entry["upper_side"], hi, lo)
            strict = entry["strict"]
            bu[:m] = np.where(strict, ufix, hi)
            entry["bl"][:m] = np.where(strict, ufix, lo)
            rhs -= entry["Mc"] @ ufix[entry["fixed"]]
            entry["box"] = (lo, hi)
        model.update(bupper=bu)
        x, _, flag, info = model.solve()
        if flag != 1:
            self._warm = None
            return None
        vmax = max(map(abs, v.tolist()))
        z_x[:] = x
        z[-1] = 1e-9 * self._g_scale * (self._b_scale + vmax)
        big.dot(z, out=Y)
        yl = Y.tolist()
        if max(yl[n:]) > 0.0:
            self._warm = None
            return None
        self.last_residual = (x, yl[:n], vmax, False)
        return x, info["iterations"], False

    def _setup_saturated(self):
        """Persistent models of the single-level saturated path (built on first need)."""
        Hu, m = self.Hu, self._m
        C = self.levels_C[0]
        k = C.shape[0]
        self._sat_bu = np.concatenate([np.ones(m), np.full(k, 1e30), np.zeros(k)])
        self._sat_bl = np.concatenate([-np.ones(m), np.full(k, -1e30), np.zeros(k)])
        sense = np.zeros(m + 2 * k, dtype=np.int32)
        sense[:m][self.fixed] = _EQ
        sense[m + k:] = _EQ
        A = np.hstack([-C, np.eye(k)])
        self._sat_models = []
        # epsilon-weighted effort in residual form: min ||r||^2 + eps ||W_u (u - u_p)||^2, r = C u - d.
        # The second, smaller eps separates strict multipliers from the eps term for demands
        # barely outside the attainable set (tried only when the first cannot be certified).
        for rel in (1e-6, 1e-10):
            eps = rel * float(np.linalg.norm(C, 2) ** 2) / float(np.linalg.norm(Hu, 2))
            H = np.zeros((m + k, m + k))
            H[:m, :m] = eps * Hu
            H[m:, m:] = np.eye(k)
            f = np.concatenate([eps * self.f_u, np.zeros(k)])
            model = daqp.Model()
            flag = model.setup(H, f, A, self._sat_bu.copy(), self._sat_bl.copy(), sense)
            flag = flag[0] if isinstance(flag, tuple) else flag
            if flag < 0:
                raise SolveFailed(f"DAQP setup failed with exit flag {flag}")
            model.settings = SETTINGS
            self._sat_models.append(model)
        self._sat_k = k
        self._lam_scale = 1e-4 * float(np.linalg.norm(C, axis=0).max())
        self._free = ~self.fixed
        self._final_cache = {}

    def _final_model(self, strict):
        """Cached QP of the effort stage for one set of strictly saturated actuators.

        With the strict actuators fixed, the level's minimisers are the u that satisfy the
        least-squares conditions of the remaining ones, ``V_r^T u_W = S_r^{-1} U_r^T (d - C_S u_S)``
        (SVD of ``C_W``); trajectories revisit the same sets, so each is factorised once.
        """
        key = strict.tobytes()
        entry = self._final_cache.get(key)
        if entry is not None:
            return entry
        m = self._m
        C = self.levels_C[0]
        fixed = self.fixed | strict
        W = ~fixed
        rows_W, rhs_map, _ = _orth_rows(C[:, W], float(np.linalg.norm(C, 2)))
        r = rows_W.shape[0]
        rows = np.zeros((r, m))
        rows[:, W] = rows_W
        sense = np.zeros(m + r, dtype=np.int32)
        sense[:m][fixed] = _EQ
        sense[m:] = _EQ
        model = None
        if int(np.sum(fixed)) + r <= m:
            model = daqp.Model()
            flag = model.setup(self.Hu, self.f_u, rows if r else np.zeros((0, m)),
                               np.concatenate([np.ones(m), np.zeros(r)]),
                               np.concatenate([-np.ones(m), np.zeros(r)]), sense)
            flag = flag[0] if isinstance(flag, tuple) else flag
            if flag < 0:
                model = None
            else:
                model.settings = SETTINGS
        entry = (model, rows, rhs_map, C[:, fixed], fixed, np.zeros(m + r), np.zeros(m + r))
        if len(self._final_cache) > 256:
            self._final_cache.clear()
        self._final_cache[key] = entry
        return entry

    def _saturated_single(self, v, lo, hi):
        """Single-level SLS when ``v`` is not attainable (module docstring, 2., with cached models)."""
        if not hasattr(self, "_sat_models"):
            self._setup_saturated()
        m, k = self._m, self._sat_k
        d = self.levels_T[0] @ v
        bu, bl = self._sat_bu, self._sat_bl
        bu[:m] = hi
        bl[:m] = lo
        bu[m + k:] = -d
        bl[m + k:] = -d
        its = 0
        for model in self._sat_models:
            model.update(bupper=bu, blower=bl)
            xe, _, flag, info = model.solve()
            its += info["iterations"]
            if flag != 1:
                continue
            lam = np.abs(info["lam"][:m])
            for rule in (0, 1):
                try:
                    x, it = self._finish(xe[:m], lam, d, lo, hi, rule)
                    self._warm = self._warm_entry(self._last_key) or None
                    return x, its + it
                except SolveFailed:
                    pass
        raise SolveFailed("saturated stage could not be certified")

    def polish(self, u_ref, v, lo, hi):
        """Exact answer from an approximate one (the CVXPY fallback), single level only.

        The actuators of ``u_ref`` on a bound with a level gradient pushing outward are
        taken as strictly saturated, then :meth:`_finish` solves and certifies the effort
        stage. Raises SolveFailed when that cannot be certified.
        """
        if not self.single:
            raise SolveFailed("polish needs a single level")
        if not hasattr(self, "_sat_models"):
            self._setup_saturated()
        C = self.levels_C[0]
        d = self.levels_T[0] @ v
        g = C.T @ (C @ u_ref - d)
        tol = 1e-7 * (1.0 + hi - lo)
        push = ((u_ref <= lo + tol) & (g > 0)) | ((u_ref >= hi - tol) & (g < 0))
        lam = np.where(push, np.abs(g), 0.0)
        u0 = np.clip(u_ref, lo, hi)
        for rule in (0, 1):
            try:
                return self._finish(u0, lam, d, lo, hi, rule)[0]
            except SolveFailed:
                pass
        raise SolveFailed("polish could not be certified")

    def _finish(self, ue, lam, d, lo, hi, rule):
        """Fix the strictly saturated actuators read from ``lam`` and solve the effort stage."""
        m = self._m
        C = self.levels_C[0]
        res = C @ ue - d
        obj_e = float(res @ res)
        # rule 0: multiplier against the size of the level gradient; rule 1: against the largest one
        thr = self._lam_scale * np.sqrt(obj_e) if rule == 0 else 1e-3 * float(lam.max())
        strict = lam > thr
        strict &= self._free
        if not strict.any():
            raise SolveFailed("no strictly saturated actuator")
        val = np.where(ue + ue > lo + hi, hi, lo)  # the bound it sits on
        model, rows, rhs_map, C_fix, fixed, fbu, fbl = self._final_model(strict)
        if model is None:
            raise SolveFailed("over-determined effort stage")
        lo2 = np.where(strict, val, lo)
        hi2 = np.where(strict, val, hi)
        rhs = rhs_map @ (d - C_fix @ lo2[fixed])
        fbu[:m] = hi2
        fbl[:m] = lo2
        fbu[m:] = rhs
        fbl[m:] = rhs
        model.update(bupper=fbu, blower=fbl)
        x, _, flag, info = model.solve()
        if flag != 1:
            raise SolveFailed(f"DAQP exit flag {flag} in the effort stage")
        eq = rows @ x - rhs
        res = C @ x - d
        # The tolerance is round-off of the objective (relative to the data), not a slack: a
        # wrongly fixed actuator raises the objective by far more than that.
        if eq @ eq > 1e-20 * (1.0 + rhs @ rhs) or float(res @ res) > obj_e + 1e-13 * (1.0 + d @ d):
            raise SolveFailed("saturated-stage certificate failed")
        # First-stage KKT on the fixed set: the level gradient must push each fixed actuator
        # strictly onto its bound (g >= 0 at a lower, <= 0 at an upper bound). The equality
        # rows already make it zero on the others, so x then minimises the level exactly and
        # the fixed set is the one every minimiser shares. Comparing objectives with the
        # epsilon solution alone is not enough: that solution is itself O(eps) suboptimal.
        g = C.T @ res
        g_fix = g[strict]
        outward = np.where(val[strict] == hi[strict], -g_fix, g_fix)
        gscale = float(np.abs(C).max()) * float(np.sqrt(res @ res)) * m
        if outward.min() <= 1e-10 * gscale:
            raise SolveFailed("a fixed actuator's level gradient does not push it onto its bound")
        self._last_key = (strict.tobytes(), (strict & (val == hi) & (hi > lo)).tobytes())
        return x, info["iterations"]


def _restrict(E, e, fixed, ufix):
    """Re-express ``E u = e`` on the free actuators with orthonormal rows (zero on fixed ones)."""
    m = fixed.size
    F = ~fixed
    if E.shape[0] == 0:
        return E, e
    eF = e - E[:, fixed] @ ufix[fixed]
    rows_F, rhs_map, perp = _orth_rows(E[:, F], 1.0)
    if perp.size and np.max(np.abs(perp @ eF)) > 1e-9 * (1.0 + np.max(np.abs(eF))):
        raise SolveFailed("fixing strictly active actuators made the levels above inconsistent")
    E2 = np.zeros((rows_F.shape[0], m))
    E2[:, F] = rows_F
    return E2, rhs_map @ eF


def lexicographic_levels(prob: DaqpSLS, v, lo, hi):
    """Level-by-level SLS for demands the exact attempt cannot meet (module docstring, 2.)."""
    B, Hu, f_u = prob.B, prob.Hu, prob.f_u
    m = B.shape[1]
    fixed = prob.fixed | (hi - lo <= 0)
    lo = lo.copy()
    hi = hi.copy()
    E = np.zeros((0, m))
    e = np.zeros(0)
    iters = 0
    x_last = None
    for T, C in zip(prob.levels_T, prob.levels_C):
        d = T @ v
        check = None
        for attempt in range(2):
            F = ~fixed
            ufix = np.where(fixed, lo, 0.0)
            E, e = _restrict(E, e, fixed, ufix)
            CF = C[:, F]
            EF = E[:, F]
            # Level residual on the affine set E u = e: G u_F - h (G has the E rows projected out).
            G = CF - (CF @ EF.T) @ EF
            h = d - C @ ufix - CF @ (EF.T @ e)
            rows_F, rhs_map, _ = _orth_rows(G, np.linalg.norm(C, 2))
            rows = np.zeros((rows_F.shape[0], m))
            rows[:, F] = rows_F
            A = np.vstack([E, rows])
            b = np.concatenate([e, rhs_map @ h])
            x, flag, it, _ = _qp(Hu, f_u, A, lo, hi, fixed, b)
            iters += it
            holds = A.shape[0] == 0 or np.max(np.abs(A @ x - b)) <= 1e-10 * (1.0 + np.max(np.abs(b)))
            if flag == 1 and holds:
                E, e = A, b
                x_last = x
                break
            if flag == 1:
                flag = -1  # reported optimal but the equalities do not hold: over-determined
            if flag != -1 or attempt == 1:
                raise SolveFailed(f"DAQP exit flag {flag} in level solve")
            # The level cannot be met: find the strictly active actuators of its
            # bounded least-squares problem from a proximal solve.
            Gt = np.zeros((G.shape[0], m))
            Gt[:, F] = G
            xs, flag, it, lam = _qp(Gt.T @ Gt, -(Gt.T @ h), E, lo, hi, fixed, e, prox=True)
            iters += it
            if flag != 1:
                raise SolveFailed(f"DAQP exit flag {flag} in level least squares")
            res = C @ xs - d
            check = float(res @ res)
            resg = Gt @ xs - h
            scale = np.max(np.linalg.norm(Gt, axis=0)) * np.sqrt(float(resg @ resg))
            strict = (~fixed) & (np.abs(lam[:m]) > 1e-6 * scale)
            if not strict.any():
                raise SolveFailed("no strictly active actuator found for an unattainable level")
            val = np.where(np.abs(xs - hi) <= np.abs(xs - lo), hi, lo)
            lo = np.where(strict, val, lo)
            hi = np.where(strict, val, hi)
            fixed = fixed | strict
        if check is not None:
            # The level objective at the answer must not exceed the proximal optimum's.
            res = C @ x_last - d
            if float(res @ res) > check + 1e-13 * (1.0 + d @ d):
                raise SolveFailed("level objective check failed")
    return x_last, iters


class DaqpWLS:
    """QCAT's weighted least squares on a persistent DAQP model, with a residual variable.

    Variables ``(u, r)``, ``r = sqrt(gamma) W_v (B u - v)`` as an equality, cost
    ``||W_u (u - u_p)||^2 + ||r||^2``: the Hessian ``diag(W_u^T W_u, I)`` is as well
    conditioned as ``W_u`` whatever gamma is (the raw ``W_u^T W_u + gamma B^T W_v^2 B``
    loses up to 1e-7 at gamma ||B||^2 = 1e8; this form stays at 1e-13).
    """

    last_residual = None  # (no warm route here; see DaqpSLS.last_residual)

    def __init__(self, B, Wv, Hu, up, gamma, fixed):
        n, m = B.shape
        sg = np.sqrt(gamma)
        H = np.zeros((m + n, m + n))
        H[:m, :m] = Hu
        H[m:, m:] = np.eye(n)
        f = np.concatenate([-(Hu @ up), np.zeros(n)])
        A = np.hstack([-sg * (Wv @ B), np.eye(n)])
        self.Mv = -sg * Wv  # equality rhs = Mv v
        self._m, self._n = m, n
        k = m + n
        self._bu = np.concatenate([np.ones(m), np.full(n, 1e30), np.zeros(n)])
        self._bl = np.concatenate([-np.ones(m), np.full(n, -1e30), np.zeros(n)])
        sense = np.zeros(k + n, dtype=np.int32)
        sense[:m][fixed] = _EQ
        sense[k:] = _EQ
        self._model = daqp.Model()
        flag = self._model.setup(H, f, A, self._bu.copy(), self._bl.copy(), sense)
        if isinstance(flag, tuple):
            flag = flag[0]
        if flag < 0:
            raise SolveFailed(f"DAQP setup failed with exit flag {flag}")
        self._model.settings = SETTINGS
        self._k = k

    def solve(self, v, lo, hi):
        m, k = self._m, self._k
        bu, bl = self._bu, self._bl
        bu[:m] = hi
        bl[:m] = lo
        rhs = self.Mv @ v
        bu[k:] = rhs
        bl[k:] = rhs
        self._model.update(bupper=bu, blower=bl)
        x, _, flag, info = self._model.solve()
        if flag != 1:
            raise SolveFailed(f"DAQP exit flag {flag}")
        return x[:m], info["iterations"], None
