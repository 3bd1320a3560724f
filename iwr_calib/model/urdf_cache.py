"""An on-disk cache of expanded URDF texts (xacro takes ~0.3 s of every command's start-up).

The key is the SHA-256 of everything the expansion depends on: the xacro file, the config file's
bytes and path, the code that runs xacro (``robot.py``), xacro's own ``__init__.py`` (for its
version) and the version of iwr-calib.
Entries live in ``$IWR_CALIB_CACHE_DIR`` (default ``$XDG_CACHE_HOME/iwr-calib`` or
``~/.cache/iwr-calib``); ``IWR_CALIB_CACHE_DIR=off`` disables the cache.  Every failure to read
or write the cache is silent: the URDF is then expanded as without a cache.
"""

from __future__ import annotations

import hashlib
import os
import secrets
from pathlib import Path

__all__ = ["cache_dir", "cached_text"]


def cache_dir() -> Path | None:
    """The cache directory, or None when the cache is off."""
    env = os.environ.get("IWR_CALIB_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "none") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "iwr-calib"


def _key(parts: list[bytes]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    return h.hexdigest()


def cached_text(kind: str, inputs: list[Path], extra: list[str], make) -> str:
    """``make()``'s text, from the cache when ``inputs`` (files) and ``extra`` (strings) are unchanged."""
    directory = cache_dir()
    if directory is None:
        return make()
    try:
        parts = [kind.encode()] + [os.fsencode(str(p)) + b"\0" + Path(p).read_bytes() for p in inputs]
        parts += [s.encode() for s in extra]
        entry = directory / f"{kind}-{_key(parts)}.txt"
    except OSError:
        return make()
    try:
        return entry.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        pass
    text = make()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tmp = directory / f".{entry.name}.{secrets.token_hex(4)}.tmp"
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, entry)
    except OSError:
        pass
    return text
