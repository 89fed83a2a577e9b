"""The Pontryagin check of a refined bang-bang turn (``docs/vehicle.md``, section 6,
"Method" 3): costates from the transition matrices of short grid intervals, multipliers from
the switching conditions."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .dynamics import CACHE, grid_integrator, pmp_functions, variational
from .request import Request

__all__ = ["pmp_check"]


def pmp_check(req: Request, structure: tuple[str, ...], durations: np.ndarray,
               n_grid: int = 16) -> dict[str, Any]:
    """Pontryagin's conditions on a bang-bang solution (no rudder state, or the fin lag alone).

    Costates ``lambda(t) = Phi(T, t)^T Psi_z^T nu`` from the variational equations; the
    multipliers ``nu`` from ``sigma = lambda^T df/dcontrol = 0`` at each switch and the
    normalisation ``H(T) = 1 + lambda^T f = 0``. Checks: ``sigma`` has the sign that makes
    each phase's control minimise ``H`` on every interior grid point (so it changes sign at
    each switch and nowhere else), and ``H = 0`` along the trajectory."""
    if req.kind not in ("none", "lag"):
        return {"applicable": False, "ok": None,
                "message": "not applicable: the rudder rate limit is a state constraint "
                           "(|delta| <= delta_max) with boundary arcs"}
    nz = 4 if req.kind == "none" else 5
    Fg = grid_integrator(n_grid)
    Vm = CACHE.get(("varmap", n_grid))
    if Vm is None:
        Vm = CACHE[("varmap", n_grid)] = variational(1).map(n_grid)
    Fp = pmp_functions()
    coef = req.vehicle.parameter_vector()
    pf = np.append(coef, 1.0 / req.Td if req.Td else 0.0)
    z = req.z0.copy()
    segs = []
    for name, T in zip(structure, durations, strict=True):
        w, c, k, cmd = req.phase_controls(name)
        if name.startswith("bang"):
            z = np.append(z[:4], cmd)
        pp = np.concatenate([coef, [T, w, c, k]])
        out = np.asarray(Fg(x0=z, p=pp)["xf"])
        Zs = np.column_stack([z, out])  # grid states, start included
        # transition matrices of the grid sub-intervals (no inversion of long-time ones)
        ps = np.tile(np.concatenate([coef, [T / n_grid, w, c, k]])[:, None], (1, n_grid))
        x0s = np.vstack([Zs[:, :-1], np.tile(np.eye(5).ravel(order="F")[:, None],
                                             (1, n_grid))])
        vs = np.asarray(Vm(x0=x0s, p=ps)["xf"])
        Psis = [vs[5:, j].reshape(5, 5, order="F")[:nz, :nz] for j in range(n_grid)]
        segs.append((name, T, cmd, Zs, Psis))
        z = out[:, -1].copy()
    # terminal constraint gradient (rows of Psi_z) in the PMP state
    rows = [3, 2] + ([1] if req.terminal == "straight" else [])
    if req.terminal == "straight" and nz == 5:
        rows.append(4)
    Psi = np.zeros((len(rows), nz))
    for i, j in enumerate(rows):
        Psi[i, j] = 1.0
    Lam = Psi.T  # lambda(T) = Lam @ nu
    lam_grid = []  # per phase: the Lambda matrices at the grid points (forward order)
    for _, _, _, _, Psis in reversed(segs):
        Ls = [Lam]
        for Pj in reversed(Psis):  # lambda(t_j) = Psi_j^T lambda(t_{j+1})
            Ls.append(Pj.T @ Ls[-1])
        Ls.reverse()
        lam_grid.append(Ls)
        Lam = Ls[0]
    lam_grid.reverse()

    Fm = CACHE.get(("pmpmap", n_grid))
    if Fm is None:
        Fm = CACHE[("pmpmap", n_grid)] = Fp.map(n_grid + 1)

    def fg(Zs: np.ndarray, ctrl: float) -> tuple[np.ndarray, np.ndarray]:
        """f and df/dcontrol at every grid state of a phase (columns)."""
        f_none, g_none, f_lag, g_lag = Fm(Zs, ctrl, pf)
        if nz == 4:
            return np.asarray(f_none)[:4], np.asarray(g_none)[:4]
        return np.asarray(f_lag), np.asarray(g_lag)

    fgs = [fg(Zs, cmd) for _, _, cmd, Zs, _ in segs]
    eqs = []
    for i in range(len(segs) - 1):  # sigma = 0 at each switch (end of phase i)
        eqs.append(fgs[i][1][:, -1] @ lam_grid[i][-1])
    eqs.append(fgs[-1][0][:, -1] @ lam_grid[-1][-1])
    A = np.vstack(eqs)
    rhs = np.zeros(A.shape[0])
    rhs[-1] = -1.0
    nu, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    resid = float(np.max(np.abs(A @ nu - rhs)))
    sig, Hs, ts = [], [], []
    bad = []
    t_cur = 0.0
    per_phase = []
    for i, (_, T, _, _, _) in enumerate(segs):
        f, g = fgs[i]
        lam = np.stack([L @ nu for L in lam_grid[i]], axis=1)  # nz x (n_grid + 1)
        s_ph = np.sum(g * lam, axis=0)
        per_phase.append(s_ph)
        sig.extend(s_ph.tolist())
        Hs.extend((1.0 + np.sum(f * lam, axis=0)).tolist())
        ts.extend((t_cur + T * np.arange(n_grid + 1) / n_grid).tolist())
        t_cur += T
    sig_max = float(np.max(np.abs(sig)))
    for i, (name, _, cmd, _, _) in enumerate(segs):
        sp = per_phase[i][1:-1] * math.copysign(1.0, cmd)  # must be < 0 inside the phase
        wrong = sp > -1e-9 * sig_max
        if np.any(wrong):
            bad.append(f"phase {i} ({name}): the switching function has the wrong sign or "
                       f"vanishes at {int(wrong.sum())} of {sp.size} interior points")
    H_max = float(np.max(np.abs(Hs)))
    ok = not bad and resid < 1e-6 and H_max < 1e-6
    msg = ("Pontryagin: the switching function changes sign at each switch and nowhere else, "
           f"H = 0 to {H_max:.1e}" if ok else "Pontryagin check failed: "
           + "; ".join(bad + ([f"multiplier residual {resid:.2e}"] if resid >= 1e-6 else [])
                       + ([f"|H| up to {H_max:.2e}"] if H_max >= 1e-6 else [])))
    return {"applicable": True, "ok": ok, "message": msg, "nu": nu.tolist(),
            "multiplier_residual": resid, "H_max": H_max, "t": np.array(ts),
            "sigma": np.array(sig), "sigma_max": sig_max}

