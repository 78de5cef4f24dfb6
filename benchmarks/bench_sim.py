"""Testbed speed: simulated seconds per wall-clock second for dm-mapping with the laser at 10 Hz.

Prints the figure for the whole run and, as a baseline measured in the same run, the bare MuJoCo physics of the
same model (mj_step only, no controller, laser or recording), so the overhead of everything else is visible.
The CPU figures count the laser's cast process too (``navscope.sim.rays``: a run of 3000 scans or more casts
beside the physics, on the second core), so that they stay the work of the whole simulation.
Target: at least 100x real time.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco

from navscope.sim import load_world, simulate
from navscope.sim.engine import TIMESTEP
from navscope.sim.model import LaserModel, RobotModel, compile_model


def _children_cpu() -> float:
    """CPU seconds of the finished child processes (the laser's cast process of each simulation)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--world", default="dm-mapping")
    ap.add_argument("--rate-laser", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    best = None
    best_cpu = None
    for i in range(args.repeat):
        t0 = time.perf_counter()
        c0 = time.process_time() + _children_cpu()
        ds = simulate(args.world, seed=i, rate_laser=args.rate_laser)
        wall = time.perf_counter() - t0
        cpu = time.process_time() + _children_cpu() - c0
        sim_s = ds.duration()
        ratio = sim_s / wall
        print(
            f"run {i}: {sim_s:.1f} simulated s in {wall:.2f} wall s = {ratio:.0f}x real time; "
            f"{cpu:.2f} CPU s = {sim_s / cpu:.0f}x ({len(ds.scans)} scans, {len(ds.events)} events)"
        )
        best = ratio if best is None else max(best, ratio)
        best_cpu = sim_s / cpu if best_cpu is None else max(best_cpu, sim_s / cpu)

    # baseline: the physics alone on the same model, replaying the run's wheel speeds (from its encoders) at the
    # controller rate: mj_step only, no controller, laser, contact bookkeeping or sensor models
    w = load_world(args.world)
    sm = compile_model(w, RobotModel(), LaserModel(), w.friction, TIMESTEP)
    m = sm.model
    d = mujoco.MjData(m)
    x0, y0, th0 = w.route.start
    d.qpos[0:3] = (x0, y0, 0.112)
    d.qpos[3:7] = (math.cos(th0 / 2), 0.0, 0.0, math.sin(th0 / 2))
    wheel_speed = ds.wheels.velocity
    sub = int(round((ds.wheels.t[1] - ds.wheels.t[0]) / TIMESTEP))
    n = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    for k in range(1, len(wheel_speed)):
        d.ctrl[:] = wheel_speed[k]
        mujoco.mj_step(m, d, nstep=sub)
        n += sub
    phys = time.perf_counter() - t0
    phys_cpu = time.process_time() - c0
    print(f"baseline (mj_step only, {n} steps): {sim_s / phys:.0f}x real time; {sim_s / phys_cpu:.0f}x per CPU s")
    print(
        f"testbed {args.world} @ {args.rate_laser:g} Hz laser: {best:.0f}x real time, {best_cpu:.0f}x per CPU s "
        f"(target >= 100x; {best_cpu / (sim_s / phys_cpu):.2f} of the bare physics speed per CPU s)"
    )


if __name__ == "__main__":
    main()
