"""Optional compiled kernel (numba) for the collocation Newton solve with the Stribeck law.

The numpy path in ``collocation._newton`` is the reference and stays available (and tested):
set FROGSLIDER_NUMBA=0 to use it, or simply run without numba installed. The kernel does the same
arithmetic on the 2K unknowns with explicit loops, so it spends ~microseconds per Newton
iteration instead of the ~80 us of small-array numpy calls.

numba's on-disk cache is keyed by the source file's path and time stamp, and an FMU is unpacked
into a new temporary folder for every run; compiling anew costs ~3 s each time. So the kernel's
source is written once to a stable per-user folder (XDG cache, keyed by its hash) and compiled
from there: the first run on a machine compiles, every later one (any FMU copy) loads the cache.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
from pathlib import Path

import numpy as np

# numba is imported (and the kernel compiled or loaded) on first use, not at import time
AVAILABLE = (os.environ.get("FROGSLIDER_NUMBA", "1") != "0"
             and importlib.util.find_spec("numba") is not None)
_compiled = None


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


def newton_stribeck():
    """The compiled Newton (see _newton_stribeck), or None where numba is off or missing."""
    global _compiled, AVAILABLE
    if _compiled is None and AVAILABLE:
        try:
            _compiled = _compile()
        except Exception:  # a broken numba install: fall back to the numpy path
            AVAILABLE = False
    return _compiled


def _compile():
    import numba

    source = "import numpy as np\n\n\n" + inspect.getsource(_newton_stribeck)
    digest = hashlib.sha256(source.encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "frogslider" / f"kernel-{digest}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "frogslider_newton_kernel.py"
        if not path.is_file() or path.read_text() != source:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(source)
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(f"frogslider_newton_kernel_{digest}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # numba's cache records the module by name
        spec.loader.exec_module(module)
        return numba.njit(cache=True, nogil=True)(module._newton_stribeck)
    except OSError:  # no writable cache: compile in memory for this process
        return numba.njit(nogil=True)(_newton_stribeck)

