"""Road specifications as the command line writes them, and speeds in km/h.

``sine``, ``bump``, ``random`` (the study's roads), ``iso:A`` .. ``iso:H`` (an ISO 8608 class;
``iso:C:SEED`` picks the realisation) or ``profile:PATH`` (a measured profile CSV).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

from halftruck_phys.parameters import (ISO_CLASSES, PARAM_BY_NAME, ROAD_CODE, ROAD_DURATION,
                                       ROAD_ISO, ROAD_PROFILE)

from halftruck.core.errors import HalftruckError
from halftruck.records.profile import RoadProfile

ROAD_SPEC_HELP = ("sine, bump, random, iso:A..iso:H (ISO 8608 class, optionally iso:C:SEED) or "
                  "profile:PATH (CSV of distance, elevation [m])")
#: Allowed speeds [km/h]: the FMU's V range.
SPEED_RANGE_KMH = (PARAM_BY_NAME["V"].lower * 3.6, PARAM_BY_NAME["V"].upper * 3.6)
#: Most speeds one study takes.
MAX_SPEEDS = 200


class RoadSpecError(HalftruckError, ValueError):
    """A road or speed the command line cannot use; the message names it and what is allowed."""


@dataclass(frozen=True)
class RoadSpec:
    """One road: how it was written, its kind (a ``ROAD_DURATION`` key) and its FMU parameters.

    Attributes
    ----------
    text : str
        The specification as written (``iso:C``), which also names the road in results.
    kind : str
        ``sine``, ``bump``, ``random``, ``iso`` or ``profile``.
    params : dict
        FMU parameters that select it.
    """

    text: str
    kind: str
    params: dict

    @property
    def slug(self) -> str:
        """:func:`road_slug` of :attr:`text`."""
        return road_slug(self.text)

    @property
    def duration(self) -> float:
        """Default simulated time [s]."""
        return ROAD_DURATION[self.kind]


def road_slug(text: str) -> str:
    """A file-name-safe name of a road specification (``iso-C``, ``profile-example_profile``);
    it reads no file."""
    if text.lower().startswith("profile:"):
        return "profile-" + re.sub(r"[^A-Za-z0-9_.-]", "_", Path(text.split(":", 1)[1]).stem)
    return re.sub(r"[^A-Za-z0-9_.-]", "-", text)


def parse_road(text: str) -> RoadSpec:
    """The :class:`RoadSpec` of ``text`` (see :data:`ROAD_SPEC_HELP`)."""
    t = text.strip()
    low = t.lower()
    if low in ("sine", "bump", "random"):
        return RoadSpec(low, low, {"road": ROAD_CODE[low]})
    if low.startswith("iso:"):
        parts = t.split(":")
        letter = parts[1].upper() if len(parts) > 1 else ""
        if len(parts) not in (2, 3) or len(letter) != 1 or letter not in ISO_CLASSES:
            raise RoadSpecError(f"road {text!r}: an ISO 8608 road is iso:A .. iso:H "
                                f"(optionally iso:C:SEED)")
        params = {"road": ROAD_ISO, "iso_class": ISO_CLASSES.index(letter) + 1}
        name = f"iso:{letter}"
        if len(parts) == 3:
            spec = PARAM_BY_NAME["road_seed"]
            try:
                seed = int(parts[2])
            except ValueError:
                seed = -1
            if spec.check(seed) or seed < 0:
                raise RoadSpecError(f"road {text!r}: the seed must be an integer in "
                                    f"{spec.allowed()}")
            params["road_seed"] = seed
            name += f":{seed}"
        return RoadSpec(name, "iso", params)
    if low.startswith("profile:"):
        path = Path(t.split(":", 1)[1]).expanduser()
        resolved = path.resolve()
        try:  # read and checked here, once: the runs carry the text to their workers
            # Messages name the path as the user wrote it; the record, the resolved one.
            profile = RoadProfile.read(path, name=str(resolved))
        except ValueError as exc:
            raise RoadSpecError(f"road {text!r}: {exc}") from None
        return RoadSpec(f"profile:{resolved}", "profile",
                        {"road": ROAD_PROFILE, "road_file": profile})
    raise RoadSpecError(f"road {text!r} unknown; allowed: {ROAD_SPEC_HELP}")


def check_covers(spec: RoadSpec, metres: float, what: str,
                 road_dx: float = PARAM_BY_NAME["road_dx"].default) -> None:
    """Refuse a profile road shorter than ``metres`` [m] plus the interpolation margin of its
    ``road_dx`` grid; ``what`` says which run needs it. Other roads are unbounded."""
    if spec.kind != "profile":
        return
    value = spec.params["road_file"]
    try:
        xs, _ = (value.points() if isinstance(value, RoadProfile)
                 else RoadProfile.read(Path(value)).points())
    except ValueError as exc:
        raise RoadSpecError(str(exc)) from None
    need = metres + 4 * road_dx
    if xs[-1] - xs[0] < need:
        raise RoadSpecError(f"road {spec.text}: the profile covers {xs[-1] - xs[0]:.6g} m; "
                            f"{what} needs {need:.6g} m")


def parse_roads(text: str) -> list[RoadSpec]:
    """A comma list of road specifications, each once."""
    specs = [parse_road(t) for t in text.split(",") if t.strip()]
    if not specs:
        raise RoadSpecError(f"road list {text!r} is empty; allowed: {ROAD_SPEC_HELP}")
    names = [s.text for s in specs]
    if len(set(names)) != len(names):
        raise RoadSpecError(f"road list {text!r} names a road twice")
    return specs


def _effective(spec: RoadSpec, params: dict) -> tuple:
    """What makes ``spec`` the road it is under ``params`` (the design's parameters): two
    specifications with the same key drive the same road."""
    from halftruck_phys.parameters import defaults, iso_gd_n0

    p = {**defaults(), **params, **spec.params}
    if spec.kind == "iso":
        return ("iso", iso_gd_n0(p), p["road_waviness"], p["road_n_min"], p["road_n_max"],
                p["road_seed"])
    if spec.kind == "random":
        return ("random", p["road_seed"])
    return (spec.text,)


def check_distinct(specs: list[RoadSpec], params: dict, flag: str = "--road") -> None:
    """Refuse a road list that names one road twice under ``params`` (``iso:C`` and
    ``iso:C:1`` when the seed is 1; every class when ``road_gd_n0`` overrides it)."""
    seen: dict = {}
    for spec in specs:
        key = _effective(spec, params)
        if key in seen:
            raise RoadSpecError(f"{flag}: {seen[key]} and {spec.text} are the same road here"
                                f"{road_note(spec, params)}; name it once")
        seen[key] = spec.text


def road_note(spec: RoadSpec, params: dict) -> str:
    """What the parameters change in an ISO road that its name does not say ('' if nothing):
    ``road_gd_n0`` replaces the class's Gd(n0); the seed of a road named without one."""
    if spec.kind != "iso":
        return ""
    notes = []
    if float(params.get("road_gd_n0", 0.0)) > 0:
        notes.append(f"Gd(n0) = {params['road_gd_n0']:g} m3 from road_gd_n0, not the class's")
    if "road_seed" not in spec.params and "road_seed" in params:
        notes.append(f"seed {int(params['road_seed'])}")
    return f" ({'; '.join(notes)})" if notes else ""


def labelled(specs: list[RoadSpec], params: dict) -> list[RoadSpec]:
    """``specs`` named for what they are under ``params``: an ISO road whose Gd(n0) comes
    from ``road_gd_n0`` is ``iso:Gd=<value>`` (its class letter would misname it)."""
    out = []
    for spec in specs:
        if spec.kind == "iso" and float(params.get("road_gd_n0", 0.0)) > 0:
            seed = f":{spec.params['road_seed']}" if "road_seed" in spec.params else ""
            spec = replace(spec, text=f"iso:Gd={params['road_gd_n0']:.4g}{seed}")
        out.append(spec)
    return out


def check_speed(kmh: float, flag: str = "--speed") -> float:
    """``kmh`` [km/h] when inside :data:`SPEED_RANGE_KMH`; returns it in m/s."""
    lo, hi = SPEED_RANGE_KMH
    if not (math.isfinite(kmh) and lo <= kmh <= hi):
        raise RoadSpecError(f"{flag} {kmh:g} km/h is outside the allowed range "
                            f"[{lo:g}, {hi:g}] km/h")
    return kmh / 3.6


def parse_speeds(text: str, flag: str = "--speed") -> list[float]:
    """Speeds [km/h] of ``START:STOP:STEP`` (both ends included) or a comma list."""
    try:
        parts = [float(v) for v in (text.split(":") if ":" in text else
                                    [v for v in text.split(",") if v.strip()])]
    except ValueError:
        raise RoadSpecError(f"{flag} {text!r}: START:STOP:STEP or a comma list of km/h") from None
    if ":" in text:
        if len(parts) != 3:
            raise RoadSpecError(f"{flag} {text!r}: START:STOP:STEP or a comma list of km/h")
        start, stop, step = parts
        if not step > 0 or stop < start:
            raise RoadSpecError(f"{flag} {text!r}: need START <= STOP and STEP > 0 (km/h)")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        if n > MAX_SPEEDS:
            raise RoadSpecError(f"{flag} {text!r} gives {n} speeds; at most {MAX_SPEEDS}")
        values = [round(start + i * step, 9) for i in range(n)]
    else:
        values = parts
    if not values:
        raise RoadSpecError(f"{flag} {text!r} is empty")
    if len(values) > MAX_SPEEDS:
        raise RoadSpecError(f"{flag} {text!r} gives {len(values)} speeds; at most {MAX_SPEEDS}")
    for v in values:
        check_speed(v, flag)
    if len(set(values)) != len(values):
        raise RoadSpecError(f"{flag} {text!r} names a speed twice")
    labels = [f"{v:g}" for v in values]  # how tables and reports name a speed
    if len(set(labels)) != len(labels):
        twin = next(lab for lab in labels if labels.count(lab) > 1)
        raise RoadSpecError(f"{flag} {text!r} names speeds that differ by less than the "
                            f"reports show: two are {twin} km/h")
    return values
