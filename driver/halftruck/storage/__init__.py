"""Files: atomic link-safe writes and folder locks, run identity and checkpoints, the one CSV
writer, and local copies of inputs that arrive by value.
"""
