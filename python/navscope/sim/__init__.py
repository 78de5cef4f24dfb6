"""The testbed: a physics-based simulation (MuJoCo) of a P2AT-class robot with laser, encoders, IMU and INS.

``simulate(world, seed)`` drives a world's route and returns a :class:`navscope.Dataset` with ground truth and
the event log read off the physics; ``simulate_to_file`` writes it (``navscope.io.save``).

World files (docs/architecture.md 3.3) take, besides the minimum there: ``description``, ``friction`` (the floor outside the
patches, default 0.8), ``duration`` (s), obstacle ``height``, ``route.tolerance`` (m, default 0.3) and
``route.push_time`` (s a blocked robot keeps pushing, default 4), mover ``box: {size}``, ``loop`` and ``delay``,
and fault kinds ``dropout`` (no return on every beam), ``freeze`` (the last scan repeated), ``noise``
(``magnitude`` = extra range sigma, m) and ``partial`` (``magnitude`` = fraction of beams lost).

The physics is MuJoCo's: a 13.2 kg skid-steer with four velocity-servoed, torque-limited wheels (so a blocked
robot's wheels keep turning and slip), walls and obstacles as static geoms, friction patches, spherical-cap
bumps, movers as mocap bodies. The sensors are models over what the physics produced (``sensors``): laser by
``mj_multiRay`` from the laser's pose on the body (it tilts with the body and sees the floor), Gaussian range
noise and 1 cm quantisation, no return = ``range_max`` (20.0 exactly, invalid by the ``Scans`` rule); encoder
ticks with a per-run scale error and the robot's own skid-steer odometry with Borenstein-type systematic errors
(a configured track width a few percent off the physics-effective one, E_b, and an unknown wheel-diameter
ratio, E_d, drawn per robot from the seed: its heading error grows with the amount turned); IMU with
bias and noise; the USARSim INS. The event log (``events``): ``contact``, ``slip``, ``bump``, ``tilt``,
``laser_fault``, ``mover_in_view``, ``degenerate_view``.

The seed drives the sensors' random streams and the operator's small variations between trials (start pose,
cruise speed); the same world, seed and overrides give the same arrays, bit for bit.
"""

from __future__ import annotations

from navscope.sim.engine import OVERRIDE_KEYS, simulate, simulate_to_file
from navscope.sim.world import BUILTIN_WORLDS, World, load_world, parse_world, world_text

__all__ = [
    "simulate",
    "simulate_to_file",
    "load_world",
    "parse_world",
    "world_text",
    "BUILTIN_WORLDS",
    "World",
    "OVERRIDE_KEYS",
]
