"""Road profiles as files for the FMU's ``road = 5``: writing them, the shipped example, and the
80-mm step of the Directive 96/53/EC Annex II test.

A profile file is CSV: a header line ``distance_m,elevation_m``, then one ``distance, elevation``
pair [m] per line, distances increasing (the format of ``halftruck_phys.profile_file``).
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np

from halftruck_phys.parameters import defaults


#: The profile shipped with the package.
EXAMPLE_PROFILE = "example_profile.csv"


def profile_text(x, z, comment: str = "") -> str:
    """CSV text of a profile: ``# comment`` lines, the header, then ``x,z`` rows [m]."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append("distance_m,elevation_m")
    lines += [f"{float(a):.6f},{float(b):.9f}" for a, b in zip(x, z)]
    return "\n".join(lines) + "\n"


def example_profile() -> tuple[np.ndarray, np.ndarray, str]:
    """The shipped example: 600 m of an ISO 8608 class B road (seed 2026) on a 5-cm grid with
    a 25-mm-deep, 0.4-m-long expansion-joint dip at 300 m.

    It is synthetic, in the format a profilometer export is converted to; it is not a
    measurement.
    """
    p = {**defaults(), "road": 4, "iso_class": 2, "road_seed": 2026, "road_dx": 0.05}
    n = 12001
    x = np.arange(n) * 0.05
    from halftruck_phys.roads import iso_road_samples  # numba: only when a road is made

    z = np.array(iso_road_samples(p, n), dtype=float)
    joint = (x >= 300.0) & (x <= 300.4)
    z[joint] -= 0.025 * 0.5 * (1 - np.cos(2 * math.pi * (x[joint] - 300.0) / 0.4))
    comment = ("Synthetic example profile (not a measurement): ISO 8608 class B, seed 2026, "
               "5-cm grid,\nwith a 25-mm expansion-joint dip at 300 m. Made by "
               "halftruck.model.profiles.example_profile().")
    return x, z, comment


def example_profile_path() -> Path:
    """Path of the shipped example profile."""
    return Path(str(resources.files("halftruck") / "data" / EXAMPLE_PROFILE))


#: Annex II step: height [m], and the tyre radius [m] whose rolling-off path the road follows.
STEP_HEIGHT = 0.080
TYRE_RADIUS = 0.5


def step_off_profile(run_up: float, run_out: float, dx: float = 0.005,
                     height: float = STEP_HEIGHT, radius: float = TYRE_RADIUS):
    """A level road ``run_up`` metres long, then an edge that drops by ``height`` [m], then
    level again for ``run_out`` metres.

    A point-contact tyre cannot follow a sheer edge; the profile is the path of the contact
    point of a tyre of ``radius`` rolling off it (the wheel centre's circle about the edge):
    ``z = -(R - sqrt(R^2 - u^2))`` over ``0 <= u <= sqrt(R^2 - (R - h)^2)``, then ``-h``.
    """
    edge = math.sqrt(radius**2 - (radius - height) ** 2)
    x = np.arange(0.0, run_up + edge + run_out + dx / 2, dx)
    u = x - run_up
    z = np.where(u <= 0.0, 0.0,
                 np.where(u < edge, -(radius - np.sqrt(np.maximum(radius**2 - u**2, 0.0))),
                          -height))
    return x, z
