"""Optimisation apart from any study: the problems, objectives and bounds, the evaluator, the GA,
the refinement, NSGA settings and front geometry.
"""
