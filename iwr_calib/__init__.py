"""iwr-calib: kinematic model and calibration toolkit for the IWR serial-parallel hybrid robot.

Conventions (used everywhere in the package)
--------------------------------------------
* Units are SI inside: metres and radians.  Millimetres and degrees appear only at the edges
  (CSV reading with ``units="mm-deg"``, printed tables), always by an explicit option.
* Poses are 4x4 homogeneous matrices ``T_A_B`` = pose of frame B expressed in frame A
  (``p_A = T_A_B @ p_B``).  Batches carry leading dimensions: ``(N, 4, 4)``.
* Quaternions are ``(qx, qy, qz, qw)``, scalar last, as in Pinocchio/Eigen.
* Frames: ``M`` the measurement frame (laser tracker, wire system), ``S`` the robot base frame
  (the POE reference: the tool frame at q = 0 with all legs 0.350 m for the ``iwr`` geometry),
  ``H`` the hexapod base frame {5} (carrying the universal joints A_i), ``T`` the tool frame on
  the moving platform (carrying the spherical joints B_i).
* Joint readings: carriage ``q1..q4`` (m, m, rad, rad) and leg lengths ``l1..l6`` (m, distance
  between the joint centres A_i and B_i as reported by the leg sensors).  The model value of a
  joint is ``reading + offset``.
"""

import os as _os

# Small dense problems (a few hundred residuals, tens of parameters) are what this toolkit
# solves; multi-threaded BLAS only adds contention on them (a 300x54 SVD took 0.35 s instead of
# 3 ms with OpenBLAS threads on a busy 2-core machine).  The variables take effect for BLAS
# libraries loaded later; one already loaded (numpy imported first) is limited through
# threadpoolctl.  Set any of the variables yourself to keep your own thread counts (then none
# is touched, so e.g. OMP_NUM_THREADS=4 alone means 4 BLAS threads in either import order).
_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_user_set = any(_var in _os.environ for _var in _BLAS_VARS)
if not _user_set:
    for _var in _BLAS_VARS:
        _os.environ[_var] = "1"


def _limit_loaded_blas() -> None:
    """numpy imported before iwr_calib: its BLAS read the variables too early; limit it now."""
    import sys

    if _user_set or "numpy" not in sys.modules:
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return
    threadpool_limits(limits=1, user_api="blas")  # stays in effect (not used as a context)


_limit_loaded_blas()

from iwr_calib.version import __version__  # noqa: E402,F401

from iwr_calib import _compat  # noqa: E402

_compat.install()


def load_robot(*args, **kwargs):
    """Load a robot: ``load_robot("iwr")``, ``"thesis_dh"`` or a config YAML path
    (see :func:`iwr_calib.model.robot.load_robot`)."""
    from iwr_calib.model.robot import load_robot as _load

    return _load(*args, **kwargs)


def __getattr__(name: str):
    if name in _compat.MOVED:  # ``iwr_calib.kinematics`` as an attribute, as in release 0.1
        import importlib

        return importlib.import_module(f"iwr_calib.{_compat.MOVED[name]}")
    raise AttributeError(f"module 'iwr_calib' has no attribute {name!r}")
