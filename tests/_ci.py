"""Skips that must not hide failures in CI.

``need(condition, reason)``: locally a missing optional dependency, data file or program skips
the test with ``reason``; when the environment variable ``CI`` is set (CI sets ``CI=true``;
``.ci/run`` installs what the tests need) it FAILS the test instead, so that a broken
environment cannot pass as green.
"""

from __future__ import annotations

import importlib
import os

import pytest


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def need(condition: bool, reason: str) -> None:
    """Skip (locally) or fail (in CI) unless ``condition``."""
    if condition:
        return
    if in_ci():
        pytest.fail(f"CI: {reason} (missing in CI is a failure, not a skip)", pytrace=False)
    pytest.skip(reason)


def need_module(name: str):
    """``pytest.importorskip`` that fails in CI."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        need(False, f"cannot import {name}: {exc}")
