"""Standards a design is judged by: Directive 96/53/EC Annex II (the road-friendly suspension
test), simulated and linearised.
"""
