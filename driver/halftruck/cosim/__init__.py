"""The truck as a co-simulated system: HalfTruck.fmu driven by Road.fmu (and Controller.fmu),
described once (:mod:`~halftruck.cosim.system`), written as SSP 1.0 (:mod:`~halftruck.cosim.ssp`)
and run by the project's Python master on fmpy (:mod:`~halftruck.cosim.master`), its C master
(:mod:`~halftruck.cosim.c_master`) or libcosim (:mod:`~halftruck.cosim.libcosim_host`)."""
