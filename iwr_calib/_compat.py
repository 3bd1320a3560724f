"""Old module names (``iwr_calib.kinematics``, ``iwr_calib.robot``, ``iwr_calib.measure.simulate``, ...) keep working.

Release 0.1 had one flat package; its module names are a contract for users' scripts, as are the
moved modules of later releases.  A meta path finder maps each old name to the module in its new
room, as the *same* module object (monkeypatching either name patches both).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

#: old module name -> new module (relative to ``iwr_calib``)
MOVED = {
    "config": "model.config", "robot": "model.robot", "geometry": "model.geometry",
    "kinematics": "model.kinematics", "closure": "model.closure", "fastkin": "model.fastkin",
    "workspace": "model.workspace", "se3": "model.se3",
    "io": "measure.csvio", "wires": "measure.wires", "simulate": "iwr.simulation",
    "objectives": "calibrate.objectives", "errormodels": "calibrate.errormodels",
    "parameters": "calibrate.parameters", "registration": "calibrate.registration",
    "identifiability": "calibrate.identifiability", "identify": "calibrate.identify",
    "presets": "calibrate.presets", "validate": "calibrate.validate", "calfile": "calibrate.calfile",
    "mcmc": "bayes.mcmc", "correlation": "bayes.correlation",
    "plots": "present.plots", "view": "present.view", "report": "present.report",
    "mcmc_plots": "present.mcmc_plots",
    "export": "deploy.export", "compensate": "iwr.compensation",
    "solidworks": "thesis.solidworks", "demo": "thesis.demo",
    # release-0.2 names (the IWR's simulation left measure/: it needs the error models of calibrate/)
    "measure.simulate": "iwr.simulation",
    # release-0.3: the ISO 9283 jobs joined the other jobs
    "metrology.iso_job": "jobs.iso9283", "metrology.iso_plan_job": "jobs.iso_plan",
    # release-0.4: one report and one show for every family; each family's parts joined its folder
    "present.serial_report": "serial.report", "present.serial_view": "serial.view", "present.show": "iwr.show",
}


class _Loader(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        return importlib.import_module(self.target)

    def exec_module(self, module) -> None:  # already executed under its new name
        return None


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        prefix, _, leaf = fullname.partition(".")
        if prefix != "iwr_calib" or leaf not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, _Loader(f"iwr_calib.{MOVED[leaf]}"))


def install() -> None:
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
