"""The testbed: a physics-based simulation (MuJoCo) of a P2AT-class robot with laser, encoders, IMU and INS.

``simulate(world, seed)`` drives a world's route and returns a :class:`navscope.Dataset` with ground truth and
the event log read off the physics; ``simulate_to_file`` writes it (``navscope.io.save``).
"""

from __future__ import annotations

from navscope.sim.engine import OVERRIDE_KEYS, simulate, simulate_to_file
from navscope.sim.world import BUILTIN_WORLDS, World, load_world, parse_world, world_text

__all__ = ["simulate", "simulate_to_file", "load_world", "parse_world", "world_text", "BUILTIN_WORLDS", "World", "OVERRIDE_KEYS"]
