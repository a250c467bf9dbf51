"""RGP-C update cost per step: the rank-one O(s^2) update against filterpy.

For s = 25, 100 and 400 basis vectors (regular 5x5, 10x10 and 20x20 grids
over the unit square, SE kernel, length scale 0.2) one sequence of
measurements of a static function plus AR(1) noise (psi = 0.97) is taken
along a slowly moving query point.  The differenced measurements (z, h', R')
of RGP-C are formed once (eqs 63, 73-79) and then fed, on the same data and
from the same prior, to

1. ``fast``: ``RGPCFilter.update_scalar`` (x += G (z - h x), P -= G (h P)
   as one in-place BLAS rank-one update that keeps P exactly symmetric,
   plus a full symmetrisation every 100 updates: O(s^2));
2. ``filterpy``: ``RGPCFilter.update_filterpy``, the filter with
   ``kalman_update = "filterpy"``: filterpy's own ``KalmanFilter.predict``
   (F = I, Q = 0) and ``update`` with H = h', R = R' (Joseph form: O(s^3)).

It prints the time per update of each, the speed-up, the whole RGP-C step
(inference of eq 63 by a Cholesky solve plus the fast update) and the
largest difference of the two filters' x and P at the end.

Usage:  python bench/bench_rgp.py [--steps N] [--repeat R]

``--steps`` is the number of updates for s = 25 (default 2000); larger s
get steps x 25 / s of them (500 and 125) so that filterpy's O(s^3) update
stays within seconds.  ``--repeat`` keeps the fastest of R timings.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from codesign.inner import RGPCFilter, regular_grid

SIZES = (25, 100, 400)


def make_filter(s, dt, tau, kalman_update="rank_one"):
    n = int(round(math.sqrt(s)))
    filt = RGPCFilter(regular_grid(n, 2), length_scale=0.2, signal_var=1.0, noise_var=0.05, tau=tau, dt=dt,
                      prior_mean=1.0, kalman_update=kalman_update)
    filt.reset()
    return filt


def measurements(s, n_steps, dt=0.025, psi=0.97, seed=0):
    """(u_k, y_k) and the RGP-C (z, h', R') of each step for a moving query point."""
    tau = -dt / math.log(psi)
    filt = make_filter(s, dt, tau)
    rng = np.random.default_rng(seed)
    noise, data, us = 0.0, [], []
    for k in range(n_steps):
        t = k * dt
        u = np.array([0.5 + 0.45 * math.sin(0.2 * t), 0.5 + 0.45 * math.sin(0.13 * t + 1.0)])
        noise = psi * noise + math.sqrt(0.05 * (1 - psi ** 2)) * rng.standard_normal()
        y = 1.0 + math.sin(3.0 * u[0]) * math.cos(2.0 * u[1]) + noise
        filt.update(u, y, t)  # z, h', R' depend on the measurements only, not on the state
        data.append((float(filt.kf.z[0, 0]), filt.kf.H[0].copy(), float(filt.kf.R[0, 0])))
        us.append((t, u, y))
    return data, us, tau, dt


def time_fast(s, data, tau, dt):
    filt = make_filter(s, dt, tau)
    t0 = time.perf_counter()
    for z, h, R in data:
        filt.update_scalar(z, h, R)
    return (time.perf_counter() - t0) / len(data), filt


def time_filterpy(s, data, tau, dt):
    filt = make_filter(s, dt, tau, "filterpy")
    t0 = time.perf_counter()
    for z, h, R in data:
        filt.update_filterpy(z, h, R)
    return (time.perf_counter() - t0) / len(data), filt


def time_full_step(s, us, tau, dt):
    """Inference (eq 63) + differencing + fast update, as the adapter runs it."""
    filt = make_filter(s, dt, tau)
    t0 = time.perf_counter()
    for t, u, y in us:
        filt.update(u, y, t)
    return (time.perf_counter() - t0) / len(us)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="updates for s = 25 (default 2000)")
    parser.add_argument("--repeat", type=int, default=3, help="keep the fastest of this many timings (default 3)")
    args = parser.parse_args(argv)
    print(f"RGP-C update per step, SE kernel on a regular 2D grid, psi = 0.97; best of {args.repeat}")
    print(f"{'s':>5} {'steps':>6} {'fast us/step':>13} {'filterpy us/step':>17} {'speed-up':>9} "
          f"{'full step us':>13} {'max|dx|':>9} {'max|dP|':>9}")
    for s in SIZES:
        n_steps = max(20, int(args.steps * 25 / s))
        data, us, tau, dt = measurements(s, n_steps)
        fast = min(time_fast(s, data, tau, dt)[0] for _ in range(args.repeat))
        ref = min(time_filterpy(s, data, tau, dt)[0] for _ in range(args.repeat))
        full = min(time_full_step(s, us, tau, dt) for _ in range(args.repeat))
        _, filt = time_fast(s, data, tau, dt)
        _, reference = time_filterpy(s, data, tau, dt)
        dx = float(np.abs(filt.kf.x - reference.kf.x).max())
        dP = float(np.abs(filt.kf.P - reference.kf.P).max())
        print(f"{s:>5} {n_steps:>6} {fast * 1e6:>13.1f} {ref * 1e6:>17.1f} {ref / fast:>8.1f}x "
              f"{full * 1e6:>13.1f} {dx:>9.1e} {dP:>9.1e}")


if __name__ == "__main__":
    main()
