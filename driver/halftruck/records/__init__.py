"""Typed records that serialise to JSON (:mod:`~halftruck.records.serial`): a simulation, a design,
an optimisation's result, a front, a speed or sensitivity study, a validation, a sweep, and a
road profile carried by value.
"""
