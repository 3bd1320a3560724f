"""The ``iwr-calib`` command line: one small module per command; :func:`main` dispatches."""

from iwr_calib.cli.app import build_parser, main  # noqa: F401
