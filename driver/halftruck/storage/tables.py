"""The one CSV writer: a header and rows as text, comma-separated, ``\\n`` line endings, fields
quoted only where they must be (RFC 4180's minimal quoting)."""

from __future__ import annotations

import csv
import io


def csv_text(header, rows) -> str:
    """``header`` and ``rows`` (iterables of strings or numbers) as CSV text."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()
