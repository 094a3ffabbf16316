"""Independent method-of-lines reference solver for the frog-slider (SPEC.md §3, §7).

Self-contained (numpy + scipy only; shares no code with the rest of ``frogslider_core``),
it solves the non-dimensional half-slab problem of SPEC §3 directly in the time domain
instead of through the convolution kernels (11), (13), (14):

* heat equation (2) on x in [0, 1]:  theta_tau = theta_xx,  theta_x(0) = 0,
  theta_x(1) + Bi (theta(1) - h_T) = Q    (non-dimensional form of (4)),  theta(x, 0) = 0 (5);
* friction heat  Q = gamma |F(zdot) zdot| p  (right-hand side of (4), scaled by (8)-(10));
* contact pressure (7):  p = max(0, int_0^1 theta dx)  (unilateral contact, SPEC §3);
* plate (1)/(12):  z' = zdot,  zdot' = eps1 (m0 h_F - F(zdot) p),  z(0) = z0, zdot(0) = 0 (5);
* set-valued (stick-slip) friction at zdot = 0 and the Stribeck law of SPEC §7.

Space is discretised either by Chebyshev collocation (boundary values eliminated through the
Neumann/Robin conditions, p by Clenshaw-Curtis quadrature) or by cell-centred finite volumes
(Robin flux at the face, p = sum of cell averages). Both give
``dtheta/dt = A theta + b g``  with the boundary flux input  ``g = Bi h_T + Q``,
integrated with ``scipy.integrate.solve_ivp`` phase by phase (sliding in a fixed direction,
or stuck), with an analytic Jacobian and terminal events at the stick-slip transitions.
"""
import numpy as np
from scipy import integrate, sparse
from scipy.integrate import solve_ivp
from scipy.sparse.linalg import splu

DEFAULTS = dict(Bi=5.0, gamma=1.87, eps1=800.0, m0=0.14,
                f_c=0.045384, f_s=0.046685, v_s=20.0, f_v=0.0, z0=0.0)


# ----------------------------------------------------------------------------- space
def _cheb(N):
    """Chebyshev-Gauss-Lobatto points on [-1, 1] (x_0 = 1) and differentiation matrix."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.r_[2.0, np.ones(N - 1), 2.0] * (-1.0) ** np.arange(N + 1)
    dX = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _clencurt(N):
    """Clenshaw-Curtis weights on [-1, 1] at the points of :func:`_cheb`."""
    th = np.pi * np.arange(N + 1) / N
    w = np.zeros(N + 1)
    ii = np.arange(1, N)
    v = np.ones(N - 1)
    if N % 2 == 0:
        w[0] = w[N] = 1.0 / (N ** 2 - 1)
        for k in range(1, N // 2):
            v -= 2.0 * np.cos(2 * k * th[ii]) / (4 * k ** 2 - 1)
        v -= np.cos(N * th[ii]) / (N ** 2 - 1)
    else:
        w[0] = w[N] = 1.0 / N ** 2
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * th[ii]) / (4 * k ** 2 - 1)
    w[ii] = 2.0 * v / N
    return w


class _Space:
    """Linear semi-discretisation of SPEC §3's heat problem, common interface:

    state u (n values);  du/dt = A u + b g;  int_0^1 theta = c.u + d g;
    theta(1) = cf.u + df g;  theta(0) = cc.u + dc g.
    """
    sparse = False


class _Chebyshev(_Space):
    """Collocation at X_j = (1 + cos(pi j/N))/2 (X_0 = 1: face, X_N = 0: centre).

    The boundary values are eliminated with theta_x(0) = 0 and theta_x(1) + Bi theta(1) = g,
    so the state is the N-1 interior values (a well-posed ODE, no algebraic constraint).
    """

    def __init__(self, N, Bi):
        x, D = _cheb(N)
        D = 2.0 * D                                   # d/dX on [0, 1]
        D2 = D @ D
        w = 0.5 * _clencurt(N)
        I, B = np.arange(1, N), np.array([0, N])
        M = np.array([[D[0, 0] + Bi, D[0, N]], [D[N, 0], D[N, N]]])
        Minv = np.linalg.inv(M)
        P = -Minv @ D[B][:, I]                        # theta_B = P theta_I + q g
        q = Minv @ np.array([1.0, 0.0])
        self.A = D2[np.ix_(I, I)] + D2[np.ix_(I, B)] @ P
        self.b = D2[np.ix_(I, B)] @ q
        self.c, self.d = w[I] + w[B] @ P, float(w[B] @ q)
        self.cf, self.df = P[0], float(q[0])
        self.cc, self.dc = P[1], float(q[1])
        self.n = N - 1


class _FiniteVolume(_Space):
    """n cell averages; faces X(s) = (1-beta) s + beta sin(pi s/2), beta = grading in [0, 1)
    (beta > 0 refines toward the face x = 1). Interior fluxes by central differences between
    cell centres, zero flux at x = 0, Robin flux at x = 1 through the half cell:
    theta_x(1) = 2 (g - Bi u_n) / (2 + Bi h_n)."""
    sparse = True

    def __init__(self, n, Bi, grading=0.0):
        s = np.linspace(0.0, 1.0, n + 1)
        xf = (1 - grading) * s + grading * np.sin(0.5 * np.pi * s)
        xf[0], xf[-1] = 0.0, 1.0
        h = np.diff(xf)
        xc = 0.5 * (xf[1:] + xf[:-1])
        k = 1.0 / np.diff(xc)                         # interior face conductances
        hn = h[-1]
        beta = 2.0 / (2.0 + Bi * hn)
        diag = np.zeros(n)
        diag[:-1] -= k
        diag[1:] -= k
        diag[-1] -= beta * Bi
        self.A = sparse.diags([k / h[1:], diag / h, k / h[:-1]], [-1, 0, 1], format="csr")
        self.b = np.zeros(n)
        self.b[-1] = beta / hn
        self.c, self.d = h.copy(), 0.0
        self.cf = np.zeros(n)
        self.cf[-1] = 2.0 / (2.0 + Bi * hn)
        self.df = hn / (2.0 + Bi * hn)
        x0, x1 = xc[0] ** 2, xc[1] ** 2               # theta ~ a + b x^2 near x = 0
        self.cc = np.zeros(n)
        self.cc[:2] = [x1 / (x1 - x0), -x0 / (x1 - x0)]
        self.dc = 0.0
        self.n = n


# ----------------------------------------------------------------------------- model
def _stribeck(f_c, f_s, v_s, f_v):
    """|F|(u) and d|F|/du for u = |zdot| >= 0 (SPEC §7); F_static = f_c + f_s."""
    def F(u):
        e = f_s * np.exp(-u / v_s)
        return f_c + e + f_v * u, -e / v_s + f_v
    return F


class _Model:
    """Right-hand side and Jacobian of one phase: sliding with sign s = +-1, or stuck (s = 0).

    State y = [u (thermal), z, zdot]. While sliding, zdot = s w with w >= 0 and
    friction = s |F|(w) p; the heat input is g = Bi h_T + gamma |F|(w) w p.
    The Chebyshev p depends on g (d != 0), i.e. on Q and thus on p itself; that linear
    loop is solved exactly: p = max(0, c.u + d Bi h_T) / (1 - d gamma |F|(w) w).
    """

    def __init__(self, sp, prm, Ffun):
        self.sp, self.F = sp, Ffun
        self.Bi, self.gam, self.eps1, self.m0 = prm["Bi"], prm["gamma"], prm["eps1"], prm["m0"]
        self.Fst = Ffun(0.0)[0]
        if sp.sparse:                                  # stuck-phase Jacobian: A and zero rows
            self.A0 = sparse.bmat([[sp.A, None], [None, sparse.csr_matrix((2, 2))]], format="csr")

    def pressure(self, y, s, hT):
        """(p, phi, dphi/dzdot, dp/du, dp/dzdot, Fmag, dFmag) at state y."""
        sp, n = self.sp, self.sp.n
        w = s * y[n + 1]
        Fm, dFm = self.F(w) if s else (self.Fst, 0.0)
        phi, dphi = (w * Fm, s * (Fm + w * dFm)) if s else (0.0, 0.0)
        a = sp.c @ y[:n] + sp.d * self.Bi * hT
        k = 1.0 - sp.d * self.gam * phi
        if a > 0:
            return a / k, phi, dphi, sp.c / k, a * sp.d * self.gam * dphi / k ** 2, Fm, dFm
        return 0.0, phi, dphi, 0.0 * sp.c, 0.0, Fm, dFm

    def rhs(self, s, hF, hT):
        sp, n = self.sp, self.sp.n

        def f(t, y):
            p, phi, _, _, _, Fm, _ = self.pressure(y, s, hT)
            g = self.Bi * hT + self.gam * phi * p
            dy = np.empty(n + 2)
            dy[:n] = sp.A @ y[:n] + sp.b * g
            dy[n] = y[n + 1] if s else 0.0
            dy[n + 1] = self.eps1 * (self.m0 * hF - s * Fm * p) if s else 0.0
            return dy
        return f

    def jac(self, s, hF, hT):
        sp, n = self.sp, self.sp.n

        def J(t, y):
            p, phi, dphi, dpdu, dpdv, Fm, dFm = self.pressure(y, s, hT)
            dgdu = self.gam * phi * dpdu
            dgdv = self.gam * (dphi * p + phi * dpdv)
            row_v = -self.eps1 * s * Fm * dpdu
            jvv = -self.eps1 * (dFm * p + s * Fm * dpdv)
            if not s:
                return self.A0 if sp.sparse else np.block(
                    [[sp.A, np.zeros((n, 2))], [np.zeros((2, n + 2))]])
            if sp.sparse:                              # b = b_n e_n: one dense row in u-block
                rows = np.r_[np.full(n, n - 1), n - 1, n, np.full(n, n + 1), n + 1]
                cols = np.r_[np.arange(n), n + 1, n + 1, np.arange(n), n + 1]
                vals = np.r_[sp.b[-1] * dgdu, sp.b[-1] * dgdv, 1.0, row_v, jvv]
                return (self.A0 + sparse.csr_matrix((vals, (rows, cols)), shape=(n + 2,) * 2)).tocsc()
            Jm = np.zeros((n + 2, n + 2))
            Jm[:n, :n] = sp.A + np.outer(sp.b, dgdu)
            Jm[:n, n + 1] = sp.b * dgdv
            Jm[n, n + 1] = 1.0
            Jm[n + 1, :n] = row_v
            Jm[n + 1, n + 1] = jvv
            return Jm
        return J


# ----------------------------------------------------------------------------- inputs
def _as_steps(h):
    """Float -> [(0, h)]; list of (t_start, value) -> sorted list. h = 0 before the first start."""
    if np.isscalar(h):
        return [(0.0, float(h))]
    return sorted((float(t), float(v)) for t, v in h)


def _value(steps, t, left=False):
    """Piecewise-constant value at t (right-continuous; left=True gives the limit from the left)."""
    val = 0.0
    for ts, v in steps:
        if ts < t or (ts == t and not left):
            val = v
    return val


def _solver(method, is_sparse):
    """solve_ivp method. The finite-volume Jacobian is tridiagonal plus two dense rows
    (dg/du and dzdot'/du, through p); scipy's default COLAMD ordering fills it almost
    completely, so Radau/BDF factorise in the natural order (O(n) fill). LSODA takes a
    dense Jacobian."""
    if not is_sparse or method == "LSODA":
        return method
    base = getattr(integrate, method)

    class _NaturalOrderLU(base):
        def __init__(self, *args, **kw):
            super().__init__(*args, **kw)

            def lu(A):
                self.nlu += 1
                return splu(sparse.csc_matrix(A), permc_spec="NATURAL")
            self.lu = lu
    return _NaturalOrderLU


# ----------------------------------------------------------------------------- driver
def simulate_mol(params, t_eval, h_F=1.0, h_T=1.0, method="Radau", scheme="chebyshev",
                 N=24, n_cells=400, rtol=1e-10, atol=1e-12, grading=0.0, friction=None):
    """Simulate SPEC §3 (paper eqs (1)-(7) in the scaled form (8)-(12)) by the method of lines.

    params   : dict with Bi, gamma, eps1, m0, f_c, f_s, v_s, f_v, z0 (missing -> SPEC defaults).
    t_eval   : output times in [0, T] (T = max(t_eval)), nondecreasing.
    h_F, h_T : float (a step at tau = 0; h(0-) = 0) or list of (t_start, value) breakpoints.
    scheme   : 'chebyshev' (N+1 Gauss-Lobatto points) or 'fv' (n_cells cells; ``grading`` in
               [0, 1) refines toward x = 1).
    friction : optional callable u -> (|F|(u), d|F|/du) for u >= 0 replacing the Stribeck law.

    Returns dict of arrays at t_eval: time, z, zdot, p, theta (= theta(1)), theta_center
    (= theta(0)), stuck, friction (F(zdot) p sliding, m0 h_F stuck; right-continuous at
    transitions), the integers nfev, n_events (stick/slip/reversal transitions) and
    events, the list of (tau, 'stick' | 'slip' | 'reverse') transitions.
    theta, theta_center and p at an h_T jump instant use the left limit of h_T (theta is
    continuous in time, SPEC §3; the schemes' boundary values carry a direct feedthrough of g).
    """
    prm = {**DEFAULTS, **(params or {})}
    t_eval = np.asarray(t_eval, dtype=float)
    T = float(t_eval.max())
    sp = (_Chebyshev(N, prm["Bi"]) if scheme.startswith("cheb")
          else _FiniteVolume(n_cells, prm["Bi"], grading))
    Ffun = friction or _stribeck(prm["f_c"], prm["f_s"], prm["v_s"], prm["f_v"])
    mdl = _Model(sp, prm, Ffun)
    solver = _solver(method, sp.sparse)
    dense_jac = sp.sparse and method == "LSODA"
    n, m0, Fst = sp.n, prm["m0"], mdl.Fst
    sF, sT = _as_steps(h_F), _as_steps(h_T)
    brk = sorted({t for t, _ in sF + sT if 0.0 < t < T} | {T})

    keys = ("z", "zdot", "p", "theta", "theta_center", "friction")
    out = {k: np.full(t_eval.shape, np.nan) for k in keys}
    out["stuck"] = np.zeros(t_eval.shape, dtype=bool)

    def record(mask, sol, s, hF, hT):
        for i in np.flatnonzero(mask):
            t = t_eval[i]
            y = sol(t) if callable(sol) else sol
            if not s:
                y = y.copy()
                y[n + 1] = 0.0
            hTb = _value(sT, t, left=True)              # continuous boundary output
            p, phi, *_, Fm, _ = mdl.pressure(y, s, hTb)
            g = prm["Bi"] * hTb + prm["gamma"] * phi * p
            out["z"][i], out["zdot"][i], out["p"][i] = y[n], y[n + 1], p
            out["theta"][i] = sp.cf @ y[:n] + sp.df * g
            out["theta_center"][i] = sp.cc @ y[:n] + sp.dc * g
            out["stuck"][i] = not s
            out["friction"][i] = s * Fm * p if s else m0 * hF

    def start_mode(y, hF, hT):
        """At zdot = 0: stick if |m0 h_F| <= F_static p, else slip in the direction of h_F."""
        p = mdl.pressure(y, 0, hT)[0]
        return 0 if abs(m0 * hF) <= Fst * p else int(np.sign(hF))

    y = np.zeros(n + 2)
    y[n] = prm["z0"]
    t, nfev, events = 0.0, 0, []
    s = start_mode(y, _value(sF, 0.0), _value(sT, 0.0))
    for tb in brk:
        hF, hT = _value(sF, t), _value(sT, t)
        if s == 0:
            s = start_mode(y, hF, hT)                 # a new h_F / h_T may break the stick
        while t < tb:
            t_arm = t + 1e-9 * max(1.0, abs(t))       # no event in the first instant (a0 = 0)
            if s:
                ev = lambda tt, yy, s=s, ta=t_arm: s * yy[n + 1] if tt > ta else 1.0
            else:
                ev = lambda tt, yy, ta=t_arm, hF=hF, hT=hT: (
                    Fst * mdl.pressure(yy, 0, hT)[0] - abs(m0 * hF) if tt > ta else 1.0)
            ev.terminal, ev.direction = True, -1
            jac = mdl.jac(s, hF, hT)
            if dense_jac:
                jac = lambda tt, yy, J=jac: J(tt, yy).toarray()
            sol = solve_ivp(mdl.rhs(s, hF, hT), (t, tb), y, method=solver, rtol=rtol,
                            atol=atol, jac=jac, dense_output=True,
                            events=ev if (s or hF) else None)   # h_F = 0: no break-away
            if sol.status < 0:
                raise RuntimeError(sol.message)
            nfev += sol.nfev
            t1 = sol.t[-1]
            last = t1 >= T
            record((t_eval >= t) & ((t_eval < t1) | (last & (t_eval <= t1))),
                   sol.sol, s, hF, hT)
            y = sol.y[:, -1].copy()
            if sol.status == 1:                       # zdot = 0 (sliding) or break-away (stuck)
                y = sol.y_events[0][0].copy()
                t1 = sol.t_events[0][0]
                y[n + 1] = 0.0
                s_new = start_mode(y, hF, hT) if s else int(np.sign(hF))
                events.append((t1, "slip" if not s else "stick" if not s_new else "reverse"))
                s = s_new
            t = t1
    if T == 0.0:
        record(t_eval == 0.0, y, s, _value(sF, 0.0), _value(sT, 0.0))
    out["time"] = t_eval
    out["nfev"], out["n_events"], out["events"] = nfev, len(events), events
    return out
