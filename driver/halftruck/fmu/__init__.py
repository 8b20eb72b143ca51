"""The FMU as an artefact: running it through fmpy, building it from the package's own sources,
exporting it for another machine and checking it in other hosts.
"""

from pathlib import Path

#: Where the FMU is built and read unless told otherwise: ``models/HalfTruck.fmu`` below the
#: working folder (``build-fmu --out`` and every command's ``--fmu``).
DEFAULT_FMU = Path("models") / "HalfTruck.fmu"
