"""Calibration of the testbed from real logs: the statistics that say how hard a log is (:mod:`.stats`), a
profile fitted from one log (:mod:`.fit`, :mod:`.profile`) that the simulator reproduces, and the comparison
of a simulated log with a real one (:mod:`.compare`)."""

from navscope.calibrate.fit import Calibration, calibrate
from navscope.sim.profile import Profile, builtin_profiles, load_profile

__all__ = ["Calibration", "calibrate", "Profile", "load_profile", "builtin_profiles"]
