"""Everything a run's folder shows: figures (``matplotlib.figure.Figure``, no pyplot), Markdown
and CSV, written from records. The only layer besides :mod:`halftruck.storage` that writes.
"""
