"""The check the hardening tests make of a refused command: one readable line on stderr, no
traceback, the expected exit status (2: bad input)."""

from __future__ import annotations

from halftruck.cli import main


def one_line(capsys, argv, needle, code=2):
    """Run ``halftruck argv`` in-process; assert its status, one line naming ``needle``."""
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == code, err
    assert "\n" not in err and "Traceback" not in err, err
    assert needle in err, err
    return err
