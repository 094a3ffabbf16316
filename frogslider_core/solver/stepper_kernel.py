"""Source of the compiled stepper (numba): ``FrogSlider._run`` for the Stribeck law, in loops.

This module is plain Python; ``kernel.py`` copies it to a stable cache folder and compiles every
function in ``JIT_FUNCTIONS`` with numba (it is not imported as ``frogslider_core.solver.stepper_kernel``
in normal use). It repeats, statement for statement, the reference path in ``slider.py`` (stick:
closed form + break-away; slip: exponential Radau IIA with step doubling, trusted single solves,
the stop located by Newton on the step length) and ``collocation.py`` (step coefficients, Newton,
``_finish``), with the same constants, so both paths take the same steps; they differ only by the
order of floating-point sums. Anything out of the ordinary -- a heat gain beyond the modes, a step
collapse, p_max, the work caps, a failed step-size control -- is not handled here: the interval is
handed back unchanged ("bail") and the reference path redoes it (refining the modes, or raising
the error with its message). The outputs of SPEC §9 are computed here for recorded intervals.

Layouts (see ``slider.FrogSlider._kernel_args``):
  st  : t, z, u, direction, stuck, h_next, trusted, trusted_hF, trusted_hT, n_steps, n_events,
        h_F, h_T                                           (the scalar state, ST_* indices)
  prm : eps1, gamma, Bi, m0, f_c, f_s, v_s, f_v, F_static, tol*ltol_factor, h_max, p_max,
        max_steps, max_events, want_z, want_theta, want_center, tail_p, tail_face, tail_center
  md  : rows lam, c, w_p, w_face, w_center                 (the thermal modes, M columns)
"""
import math

import numpy as np

ST_T, ST_Z, ST_U, ST_DIR, ST_STUCK, ST_HNEXT, ST_TRUST, ST_THF, ST_THT, ST_NSTEPS, ST_NEVENTS, \
    ST_HF, ST_HT = range(13)
(P_EPS1, P_GAMMA, P_BI, P_M0, P_FC, P_FS, P_VS, P_FV, P_FSTATIC, P_LTOL, P_HMAX, P_PMAX,
 P_MAXSTEPS, P_MAXEVENTS, P_WZ, P_WTHETA, P_WCENTER, P_TAILP, P_TAILFACE, P_TAILCENTER) = range(20)
# outputs, in the order of parameters.OUTPUTS
O_Z, O_ZDOT, O_P, O_THETA, O_CENTER, O_FRICTION, O_STUCK = range(7)

# reasons for handing an interval back to the reference path
BAIL_HEAT, BAIL_COLLAPSE, BAIL_PRESSURE, BAIL_PMAX, BAIL_STEPS, BAIL_EVENTS, BAIL_CONTROL, \
    BAIL_STOP = range(1, 9)


def _newton_stribeck(P0, B, hA, u0, eps1, gamma, Bi, hT, drive, f_c, f_s, v_s, f_v, U, G,
                     max_iter):
    """Newton on (U, G) for the Radau collocation of SPEC §3 (see collocation._newton).

    Returns status: 0 converged, 1 not converged, 2 non-finite, 3 singular.
    """
    K = U.shape[0]
    n = 2 * K
    J = np.zeros((n, n))
    R = np.zeros(n)
    p = np.zeros(K)
    f = np.zeros(K)
    fp = np.zeros(K)
    F = np.zeros(K)
    Bm = np.zeros((K, K))
    previous = np.inf
    for it in range(max_iter):
        for j in range(K):
            s = P0[j]
            for i in range(K):
                s += B[j, i] * G[i]
            if s > 0.0:
                p[j] = s
                for i in range(K):
                    Bm[j, i] = B[j, i]
            else:
                p[j] = 0.0
                for i in range(K):
                    Bm[j, i] = 0.0
            e = np.exp(-U[j] / v_s)
            f[j] = f_c + f_s * e + f_v * U[j]
            fp[j] = -f_s / v_s * e + f_v
            F[j] = eps1 * (drive - f[j] * p[j])
        for j in range(K):
            s = U[j] - u0
            for i in range(K):
                s -= hA[j, i] * F[i]
            R[j] = s
            R[K + j] = G[j] - Bi * hT - gamma * f[j] * U[j] * p[j]
        for j in range(n):
            if not np.isfinite(R[j]):
                return 2
        for j in range(K):
            for i in range(K):
                J[j, i] = hA[j, i] * eps1 * fp[i] * p[i]
                s = 0.0
                for l in range(K):
                    s += hA[j, l] * f[l] * Bm[l, i]
                J[j, K + i] = eps1 * s
                J[K + j, i] = 0.0
                J[K + j, K + i] = -gamma * f[j] * U[j] * Bm[j, i]
            J[j, j] += 1.0
            J[K + j, j] = -gamma * (fp[j] * U[j] + f[j]) * p[j]
            J[K + j, K + j] += 1.0
        # Gaussian elimination with partial pivoting, in place on J and R
        for c in range(n):
            piv = c
            big = abs(J[c, c])
            for r in range(c + 1, n):
                if abs(J[r, c]) > big:
                    big = abs(J[r, c])
                    piv = r
            if big == 0.0 or not np.isfinite(big):
                return 3
            if piv != c:
                for k in range(n):
                    tmp = J[c, k]
                    J[c, k] = J[piv, k]
                    J[piv, k] = tmp
                tmp = R[c]
                R[c] = R[piv]
                R[piv] = tmp
            for r in range(c + 1, n):
                m = J[r, c] / J[c, c]
                if m != 0.0:
                    for k in range(c, n):
                        J[r, k] -= m * J[c, k]
                    R[r] -= m * R[c]
        for c in range(n - 1, -1, -1):
            s = R[c]
            for k in range(c + 1, n):
                s -= J[c, k] * R[k]
            R[c] = s / J[c, c]
        worst = 0.0
        for j in range(K):
            U[j] -= R[j]
            G[j] -= R[K + j]
            if not (np.isfinite(U[j]) and np.isfinite(G[j])):
                return 2
            worst = max(worst, abs(R[j]) / (1.0 + abs(U[j])), abs(R[K + j]) / (1.0 + abs(G[j])))
        # as collocation.newton_converged: 1e-13, or stagnation at round-off
        if worst <= 1e-13 or (it >= 3 and worst <= 1e-10 and worst > 0.25 * previous):
            return 0
        previous = worst
    return 1


def _phis(z, K, out):
    """phi_1..phi_K of one z <= 0 into out[0..K-1], as thermal_modes.phi_functions."""
    if z == 0.0:
        out[0] = 1.0
    else:
        out[0] = math.expm1(z) / z
    fact = 1.0
    for k in range(2, K + 1):
        if abs(z) < 1.0:  # 20-term Taylor series: the recursion cancels badly here
            kf = 1.0
            for j in range(2, k + 1):
                kf *= j
            term = 1.0 / kf
            s = 0.0
            for j in range(20):
                s += term
                term = term * z / (j + k + 1)
            out[k - 1] = s
        else:
            out[k - 1] = (out[k - 2] - 1.0 / fact) / z
        fact *= k


def _coefficients(h, cR, L, fact, md, tail_p, ck, cE, cWpE, cB, cCW, cnext):
    """Slot of the step coefficients for h (collocation.ExpRadau.coefficients), computed into
    the cache's oldest slot if h is not there."""
    C = ck.shape[0]
    for s in range(C):
        if ck[s] == h:
            return s
    s = cnext[0]
    cnext[0] = (s + 1) % C
    K = cR.shape[0]
    M = md.shape[1]
    ph = np.empty(K)
    scale = np.empty(K)
    for j in range(K):
        pw = cR[j]
        for k in range(K):
            scale[k] = fact[k] * pw  # k! c_j^(k+1)
            pw *= cR[j]
        for i in range(K):
            cB[s, j, i] = 0.0
        for m in range(M):
            lam, c, w_p = md[0, m], md[1, m], md[2, m]
            z = -cR[j] * h * lam
            _phis(z, K, ph)
            e = math.exp(z)
            cE[s, j, m] = e
            cWpE[s, j, m] = w_p * e
            for i in range(K):
                w = 0.0
                for k in range(K):
                    w += L[i, k] * scale[k] * ph[k]
                w *= h
                cB[s, j, i] += w_p * c * w
                if j == K - 1:
                    cCW[s, m, i] = c * w
        cB[s, j, j] += tail_p
    ck[s] = h
    return s


def _solve(h, a0, z0, u0, g0, f0, drive, hT, direction, ctx, a_end, res):
    """One collocation step (collocation.solve_step + _finish) from (a0, z0, u0), the initial
    guess from the flux g0 and u' f0 at the start, into a_end and res = (z_end, U[0..K-1], G[...],
    P[...], F[...]); ctx = the constants and the coefficient cache (see run_intervals).
    Returns 0, 1 (Newton failed), 2 (heat beyond the modes)."""
    prm, cR, A, L, fact, md, ck, cE, cWpE, cB, cCW, cnext = ctx
    K = cR.shape[0]
    M = md.shape[1]
    s = _coefficients(h, cR, L, fact, md, prm[P_TAILP], ck, cE, cWpE, cB, cCW, cnext)
    P0 = np.empty(K)
    for j in range(K):
        acc = 0.0
        for m in range(M):
            acc += cWpE[s, j, m] * a0[m]
        P0[j] = acc
    hA = h * A
    U = np.empty(K)
    G = np.empty(K)
    for j in range(K):
        U[j] = u0 + cR[j] * h * f0
        G[j] = g0
    eps1, gamma, Bi = prm[P_EPS1], prm[P_GAMMA], prm[P_BI]
    f_c, f_s, v_s, f_v = prm[P_FC], prm[P_FS], prm[P_VS], prm[P_FV]
    status = _newton_stribeck(P0, cB[s], hA, u0, eps1, gamma, Bi, hT, drive, f_c, f_s, v_s, f_v,
                              U, G, 30)
    if status != 0:
        return 1
    closed = False
    gain = -np.inf
    for j in range(K):
        acc = P0[j]
        for i in range(K):
            acc += cB[s, j, i] * G[i]
        f = f_c + f_s * math.exp(-U[j] / v_s) + f_v * U[j]
        if acc > 0.0:  # no heat where the contact is open, and no closure to fail
            closed = True
            gain = max(gain, gamma * f * U[j])
        P = max(acc, 0.0)
        res[1 + j] = U[j]
        res[1 + K + j] = G[j]
        res[1 + 2 * K + j] = P
        res[1 + 3 * K + j] = eps1 * (drive - f * P)
    if closed and prm[P_TAILP] * gain >= 0.5:
        return 2
    for m in range(M):
        acc = cE[s, K - 1, m] * a0[m]
        for i in range(K):
            acc += cCW[s, m, i] * G[i]
        a_end[m] = acc
    acc = 0.0
    for i in range(K):
        acc += hA[K - 1, i] * U[i]
    res[0] = z0 + direction * acc
    return 0


def _pressure(a, heat_gain, hT, prm, md):
    """slider.FrogSlider._pressure; returns -1.0 where the tail closure fails (bail)."""
    M = md.shape[1]
    num = 0.0
    for m in range(M):
        num += md[2, m] * a[m]
    num += prm[P_TAILP] * prm[P_BI] * hT
    if num <= 0.0:
        return 0.0
    den = 1.0 - prm[P_TAILP] * heat_gain
    if den <= 0.5:
        return -1.0
    return num / den


def _fric(u, prm):
    return prm[P_FC] + prm[P_FS] * math.exp(-u / prm[P_VS]) + prm[P_FV] * u


def _slip_direction(drive, fallback):
    """stickslip.slip_direction"""
    if drive != 0.0:
        return math.copysign(1.0, drive)
    return fallback


def _start_slip(st, m0_hF):
    st[ST_TRUST] = 0.0
    st[ST_STUCK] = 0.0
    st[ST_DIR] = _slip_direction(m0_hF, st[ST_DIR])
    st[ST_U] = 0.0


def _stuck_a(a0, s, hT, prm, md, out):
    """Closed-form modal amplitudes after time s while stuck (slider._stuck_modes)."""
    M = md.shape[1]
    gain = prm[P_BI] * hT
    for m in range(M):
        z = -s * md[0, m]
        phi1 = 1.0 if z == 0.0 else math.expm1(z) / z
        out[m] = math.exp(z) * a0[m] + (s * phi1) * (gain * md[1, m])


def _stuck_p(a0, s, hT, prm, md):
    M = md.shape[1]
    gain = prm[P_BI] * hT
    acc = 0.0
    for m in range(M):
        z = -s * md[0, m]
        phi1 = 1.0 if z == 0.0 else math.expm1(z) / z
        acc += (math.exp(z) * a0[m] + (s * phi1) * (gain * md[1, m])) * md[2, m]
    return max(0.0, acc + prm[P_TAILP] * prm[P_BI] * hT)


def _advance_stuck(st, a, remaining, h_F, hT, xtol, prm, md, work):
    """slider._advance_stuck: returns 1 if the plate broke away."""
    m0_hF = prm[P_M0] * h_F
    Fs = prm[P_FSTATIC]
    p0 = _pressure(a, 0.0, hT, prm, md)
    if not abs(m0_hF) <= Fs * p0:
        _start_slip(st, m0_hF)
        return 1
    Kg = int(min(512, max(4, math.ceil(remaining / 0.005))))
    k = -1
    for i in range(1, Kg + 1):
        if abs(m0_hF) > Fs * _stuck_p(a, remaining * i / Kg, hT, prm, md):
            k = i - 1
            break
    if k < 0:
        _stuck_a(a, remaining * Kg / Kg, hT, prm, md, work)  # the grid's last point, as numpy
        a[:] = work
        st[ST_T] += remaining
        return 0
    lo = 0.0 if k == 0 else remaining * k / Kg
    hi = remaining * (k + 1) / Kg
    # _locate_breakaway
    drive = abs(m0_hF)
    target = drive / Fs if Fs > 0 else 0.0
    tail = prm[P_TAILP] * prm[P_BI] * hT
    M = md.shape[1]
    guess = 0.5 * (lo + hi)
    for _ in range(100):
        _stuck_a(a, guess, hT, prm, md, work)
        acc = 0.0
        for m in range(M):
            acc += md[2, m] * work[m]
        p = max(0.0, acc + tail)
        if Fs * p < drive:
            hi = guess
        else:
            lo = guess
        if hi - lo <= xtol:
            break
        dp = 0.0
        for m in range(M):
            dp += md[2, m] * (md[1, m] * (prm[P_BI] * hT) - md[0, m] * work[m])
        nxt = guess - (p - target) / dp if dp != 0.0 else 0.5 * (lo + hi)
        if abs(nxt - guess) <= xtol:
            if hi == guess or guess == lo:
                nxt = guess + xtol
        guess = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    _stuck_a(a, hi, hT, prm, md, work)
    a[:] = work
    st[ST_T] += hi
    _start_slip(st, m0_hF)
    return 1


def _scaled(v, d, den, ltol):
    """One quantity's share of the step-doubling estimate: |d| / (2^order - 1), relative to
    ltol (1 + |v|)."""
    return abs(d) / den / (ltol * (1.0 + abs(v)))


def _error(full_a, full_r, half_a, half_r, K, prm, md):
    """slider._error (the scaled step-doubling estimate), for order 2K-1: u and p at the step
    end, and z, theta(1), theta(0) where they are outputs (rows 3, 4 of md weigh the modes)."""
    M = md.shape[1]
    ltol = prm[P_LTOL]
    den = 2.0 ** (2 * K - 1) - 1.0
    worst = max(_scaled(half_r[K], half_r[K] - full_r[K], den, ltol),
                _scaled(half_r[3 * K], half_r[3 * K] - full_r[3 * K], den, ltol))
    if prm[P_WZ] != 0.0:
        worst = max(worst, _scaled(half_r[0], half_r[0] - full_r[0], den, ltol))
    for row, flag in ((3, P_WTHETA), (4, P_WCENTER)):
        if prm[flag] != 0.0:
            v = 0.0
            d = 0.0
            for m in range(M):
                v += md[row, m] * half_a[m]
                d += md[row, m] * (half_a[m] - full_a[m])
            worst = max(worst, _scaled(v, d, den, ltol))
    return worst


def _dense_scan(u0, U, dense, K):
    """The collocation polynomial of u on the dense samples: its argmin, its min and the first
    sample below 0 (-1: none)."""
    S = dense.shape[0]
    best = np.inf
    kb = 0
    kneg = -1
    for q in range(S):
        v = dense[q, 0] * u0
        for j in range(K):
            v += dense[q, 1 + j] * U[j]
        if v < best:
            best = v
            kb = q
        if v < 0.0 and kneg < 0:
            kneg = q
    return kb, best, kneg


def _advance_slip(st, a, remaining, h_F, hT, xtol, ctx, dense, samples, bufa, bufr, out2):
    """slider._advance_slip. out2 = (event, n solves counted as steps); returns a bail code."""
    prm, cR, md = ctx[0], ctx[1], ctx[5]
    K = cR.shape[0]
    eps1, gamma, Bi = prm[P_EPS1], prm[P_GAMMA], prm[P_BI]
    d = st[ST_DIR]
    drive = d * prm[P_M0] * h_F
    z0, u0 = st[ST_Z], st[ST_U]
    f0 = _fric(u0, prm)
    p0 = _pressure(a, gamma * f0 * u0, hT, prm, md)
    if p0 < 0.0:
        return BAIL_PRESSURE
    # the start's flux g and u' (the Newton's first guess in every solve of this step)
    sg, sf = Bi * hT + gamma * f0 * u0 * p0, eps1 * (drive - f0 * p0)
    h = min(st[ST_HNEXT], remaining)
    expo = 1.0 / (2 * K)
    trusted = (h == remaining and 8.0 * h <= st[ST_HNEXT] and st[ST_TRUST] != 0.0
               and st[ST_THF] == h_F and st[ST_THT] == hT)
    # buffers: 0 full, 1 mid, 2 half (the accepted two-step value), 3 scratch
    FULL, MID, HALF, SCR = 0, 1, 2, 3
    sol = HALF
    n = 0
    err = 0.0
    while trusted:
        n += 1
        r = _solve(h, a, z0, u0, sg, sf, drive, hT, d, ctx, bufa[FULL], bufr[FULL])
        if r == 2:
            return BAIL_HEAT
        if r == 0:
            sol = FULL
            break
        trusted = False
    while not trusted:
        n += 1
        if n > 200:
            return BAIL_CONTROL
        r = _solve(h, a, z0, u0, sg, sf, drive, hT, d, ctx, bufa[FULL], bufr[FULL])
        if r == 0:
            r = _solve(0.5 * h, a, z0, u0, sg, sf, drive, hT, d, ctx, bufa[MID], bufr[MID])
        if r == 0:
            r = _solve(0.5 * h, bufa[MID], bufr[MID][0], bufr[MID][K], bufr[MID][2 * K],
                       bufr[MID][4 * K], drive, hT, d, ctx, bufa[HALF], bufr[HALF])
        if r == 2:
            return BAIL_HEAT
        if r == 0:
            err = _error(bufa[FULL], bufr[FULL], bufa[HALF], bufr[HALF], K, prm, md)
        else:
            err = np.inf
        if err <= 1.0:
            sol = HALF
            break
        if np.isfinite(err):
            h *= max(0.1, 0.9 * err ** -expo)
        else:
            h *= 0.25
        if h < 1e-14 * max(1.0, st[ST_T]):
            return BAIL_COLLAPSE
    if not trusted:
        fac = 4.0 if err == 0.0 else min(4.0, max(0.2, 0.9 * err ** -expo))
        if h < remaining:
            st[ST_HNEXT] = min(h * fac, prm[P_HMAX])
        else:
            allowed = np.inf if err == 0.0 else 0.9 * h * err ** -expo
            st[ST_HNEXT] = max(st[ST_HNEXT], min(allowed, 4.0 * st[ST_HNEXT], prm[P_HMAX]))
        st[ST_TRUST] = 1.0
        st[ST_THF] = h_F
        st[ST_THT] = hT
    u1 = bufr[sol][K]
    event = u1 < 0.0
    h_neg = h
    kmin, vmin, kneg = _dense_scan(u0, bufr[FULL][1:1 + K], dense, K)
    failed = False
    if not event and vmin < 0.0:
        h_neg = h * samples[kmin]
        r = _solve(h_neg, a, z0, u0, sg, sf, drive, hT, d, ctx, bufa[SCR], bufr[SCR])
        if r == 2:
            return BAIL_HEAT
        if r == 1:
            failed = True
        else:
            event = bufr[SCR][K] < 0.0
    res = sol
    if event and not failed:
        # _locate_stop: first h* in (0, h_neg] with u = 0, Newton on the step length
        lo = 0.0
        hi = h_neg
        guess = hi * samples[kneg] if kneg >= 0 else 0.5 * hi  # first guess: the dense output
        if not (lo < guess < hi):
            guess = 0.5 * (lo + hi)
        for _ in range(200):
            r = _solve(guess, a, z0, u0, sg, sf, drive, hT, d, ctx, bufa[SCR], bufr[SCR])
            if r == 2:
                return BAIL_HEAT
            if r == 1:
                failed = True
                break
            u = bufr[SCR][K]
            if u < 0.0:
                hi = guess
            else:
                lo = guess
            if hi - lo <= xtol or u == 0.0:
                break
            du = bufr[SCR][4 * K]
            nxt = guess - u / du if du != 0.0 else 0.5 * (lo + hi)
            if not (lo < nxt < hi):
                nxt = 0.5 * (lo + hi)
            if abs(nxt - guess) <= xtol:
                nxt = min(hi, guess + xtol) if u > 0.0 else guess
                r = _solve(nxt, a, z0, u0, sg, sf, drive, hT, d, ctx, bufa[SCR], bufr[SCR])
                if r == 2:
                    return BAIL_HEAT
                if r == 1:
                    failed = True
                guess = nxt
                break
            guess = nxt
        if not failed:
            h = guess
            res = SCR
    if failed:  # a sub-step failed: retry this step shorter (no progress yet)
        st[ST_HNEXT] = 0.25 * h
        st[ST_TRUST] = 0.0
        if st[ST_HNEXT] < 1e-14 * max(1.0, st[ST_T]):
            return BAIL_STOP
        out2[0] = 0
        out2[1] = n
        return 0
    a[:] = bufa[res]
    st[ST_Z] = bufr[res][0]
    u1 = 0.0 if event else bufr[res][K]
    st[ST_U] = u1
    st[ST_T] += h
    p = _pressure(a, gamma * _fric(u1, prm) * u1, hT, prm, md)
    if p < 0.0:
        return BAIL_PRESSURE
    if not p <= prm[P_PMAX]:
        return BAIL_PMAX
    if event:
        st[ST_U] = 0.0
        st[ST_TRUST] = 0.0
        if abs(prm[P_M0] * h_F) <= prm[P_FSTATIC] * p:
            st[ST_STUCK] = 1.0
        else:
            st[ST_DIR] = _slip_direction(prm[P_M0] * h_F, -st[ST_DIR])
    out2[0] = 1 if event else 0
    out2[1] = n
    return 0


def _run_one(st, a, dt, h_F, hT, ctx, dense, samples, bufa, bufr, work):
    """slider._run for one held-input interval; returns 0 or a bail code."""
    prm, md = ctx[0], ctx[5]
    t_end = st[ST_T] + dt
    xtol = 8.0 * 2.220446049250313e-16 * max(1.0, abs(t_end))
    steps = 0
    events = 0
    out2 = np.zeros(2, dtype=np.int64)
    while st[ST_T] < t_end:
        remaining = t_end - st[ST_T]
        if remaining <= xtol:
            st[ST_T] = t_end
            break
        if st[ST_STUCK] != 0.0:
            ev = _advance_stuck(st, a, remaining, h_F, hT, xtol, prm, md, work)
            steps += 1
        else:
            r = _advance_slip(st, a, remaining, h_F, hT, xtol, ctx, dense, samples, bufa, bufr,
                              out2)
            if r != 0:
                return r
            ev = out2[0]
            steps += out2[1]
        if ev:
            events += 1
            st[ST_NEVENTS] += 1.0
        if steps > prm[P_MAXSTEPS]:
            return BAIL_STEPS
        if events > prm[P_MAXEVENTS]:
            return BAIL_EVENTS
    st[ST_T] = t_end
    st[ST_NSTEPS] += steps
    return 0


def outputs(st, a, h_F, prm, md, out):
    """slider.FrogSlider.outputs (all seven, OUTPUTS order); returns False to bail."""
    M = md.shape[1]
    u, d, hT = st[ST_U], st[ST_DIR], st[ST_HT]
    stuck = st[ST_STUCK] != 0.0
    f = _fric(u, prm)
    heat_gain = 0.0 if stuck else prm[P_GAMMA] * f * u
    p = _pressure(a, heat_gain, hT, prm, md)
    if p < 0.0:
        return False
    g = prm[P_BI] * hT + heat_gain * p
    face = 0.0
    center = 0.0
    for m in range(M):
        face += md[3, m] * a[m]
        center += md[4, m] * a[m]
    out[O_Z] = st[ST_Z]
    out[O_ZDOT] = d * u
    out[O_P] = p
    out[O_THETA] = face + prm[P_TAILFACE] * g
    out[O_CENTER] = center + prm[P_TAILCENTER] * g
    m0_hF = prm[P_M0] * h_F
    Fs = prm[P_FSTATIC]
    if stuck and abs(m0_hF) <= Fs * p:
        out[O_STUCK] = 1.0
        out[O_FRICTION] = m0_hF
    elif stuck:
        out[O_STUCK] = 0.0
        out[O_FRICTION] = _slip_direction(m0_hF, d) * Fs * p
    else:
        out[O_STUCK] = 0.0
        out[O_FRICTION] = d * f * p
    return True


def run_intervals(st, a, dts, hFs, hTs, record, rec_hF, out, prm, cR, A, L, fact, md, dense,
                  samples, ck, cE, cWpE, cB, cCW, cnext):
    """Advance through the held-input intervals dts[i] (inputs hFs[i], hTs[i]); after each
    interval with record[i] the outputs (with h_F = rec_hF[i]) go to the next row of out.

    st, a are updated interval by interval. Returns (intervals done, rows written, bail code):
    on a bail, st and a are the state at the start of the interval handed back.
    """
    M = md.shape[1]
    K = cR.shape[0]
    ws = np.empty(st.shape[0])
    wa = np.empty(M)
    work = np.empty(M)
    bufa = np.empty((4, M))
    bufr = np.empty((4, 1 + 4 * K))
    ctx = (prm, cR, A, L, fact, md, ck, cE, cWpE, cB, cCW, cnext)  # what every solve needs
    row = 0
    for i in range(dts.shape[0]):
        ws[:] = st
        wa[:] = a
        if dts[i] > 0.0:
            r = _run_one(ws, wa, dts[i], hFs[i], hTs[i], ctx, dense, samples, bufa, bufr, work)
            if r != 0:
                return i, row, r
            ws[ST_HF] = hFs[i]
            ws[ST_HT] = hTs[i]
        if record[i]:
            if not outputs(ws, wa, rec_hF[i], prm, md, out[row]):
                return i, row, BAIL_PRESSURE
        st[:] = ws
        a[:] = wa
        if record[i]:
            row += 1
    return dts.shape[0], row, 0


JIT_FUNCTIONS = ("_newton_stribeck", "_phis", "_coefficients", "_solve", "_pressure", "_fric",
                 "_slip_direction", "_start_slip", "_stuck_a", "_stuck_p", "_advance_stuck",
                 "_scaled", "_error", "_dense_scan", "_advance_slip", "_run_one", "outputs", "run_intervals")
