"""A plain (non-editable) install carries every file the package reads at run time.

The robot description (``robots/``) and the thesis' data (``data/``) live at the top of the
repository; the package reaches them through ``iwr_calib/_robots`` and ``iwr_calib/_data``, which
``pyproject.toml`` ships as package data.  This checks, without building a wheel, that each file
the code opens lies under the package folder and matches a package-data pattern of its
sub-package, so a wheel would contain it.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from iwr_calib.model import config
from iwr_calib.thesis import explain, publications, solidworks

REPO = Path(__file__).resolve().parents[1]


def _package_data() -> dict[str, list[str]]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    return project["tool"]["setuptools"]["package-data"]


def _shipped(path: Path) -> bool:
    """Whether a package-data glob (setuptools semantics: ``*`` stays within one folder) names ``path``."""
    for package, patterns in _package_data().items():
        root = config.PACKAGE_DIR.parent / Path(*package.split("."))
        if any(path in set(root.glob(p)) for p in patterns):
            return True
    return False


def test_every_runtime_file_is_package_data():
    files = [config.XACRO_PATH, config.LOOPS_PATH, *sorted(config.CONFIG_DIR.glob("*.yaml")),
             solidworks.DATA_PATH, solidworks.THESIS_TABLES_PATH, explain.TABLE2_PATH,
             *publications.TABLES.values()]
    assert len(files) >= 9
    for f in files:
        assert f.is_file(), f
        assert _shipped(f), f"{f} is read at run time but not shipped (pyproject package-data)"


def test_package_views_are_the_repository_files():
    # the package's views and the repository's files are the same bytes (symbolic links)
    assert (config.ROBOTS_DIR / "iwr.urdf.xacro").read_bytes() == (REPO / "robots" / "iwr.urdf.xacro").read_bytes()
    assert solidworks.DATA_PATH.read_bytes() == (REPO / "data" / "solidworks_ch5.csv").read_bytes()
