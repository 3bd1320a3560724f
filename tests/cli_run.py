"""Running the command line inside a test: ``run`` gives (exit status, stdout, stderr), ``ok`` the
stdout of a run that must succeed (its stderr in the failure message)."""

from __future__ import annotations

from iwr_calib.cli.app import main


def run(capsys, *argv):
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def ok(capsys, *argv) -> str:
    rc, out, err = run(capsys, *argv)
    assert rc == 0, err
    return out
