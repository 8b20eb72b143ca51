"""Study entry points: each computes its record through the layers below, then hands it to
:mod:`halftruck.reports` (and :mod:`halftruck.storage` for checkpoints).
"""
