"""The model outside the FMU: road specifications and profiles, parameter files, the independent
scipy reference, exact spectral figures of linear designs, realisations of random roads and
their intervals, the study's numbers.
"""
