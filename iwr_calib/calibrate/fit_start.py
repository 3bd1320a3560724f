"""What every fit of the IWR starts from: the poses whose loops close (:func:`closable_subset`), the
error model registered to the data (:func:`registered_error_model`), the measured targets' priors
(:func:`target_prior_and_fixed`) and why some parameters cannot act on the data (:func:`idle_joint_notes`).

Shared by :mod:`iwr_calib.calibrate.identify` and :mod:`iwr_calib.calibrate.identify_forward` (the
first re-exports the names here).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.objectives import LASER_TRACKER, Dataset, Noise
from iwr_calib.errors import DataError
from iwr_calib.model import kinematics as K
from iwr_calib.model.geometry import Geometry


def closable_subset(geometry: Geometry, data: Dataset, kind: str) -> tuple[Dataset, list[int]]:
    """For the forward objective, the poses whose loops close with ``geometry`` and the 1-based
    rows of the others (left out, not fatal); the inverse objective needs no closure."""
    if kind != "forward":
        return data, []
    closed = K.tool_poses(geometry, data.q, data.legs, raise_on_failure=False).converged
    if closed.all():
        return data, []
    if not closed.any():
        raise DataError(f"the loops of none of the {data.n} poses could be closed with the nominal "
                        "geometry (readings outside the workspace?)")
    return data.subset(np.nonzero(closed)[0]), [int(x) for x in data.rows[~closed]]


def registered_error_model(robot, data: Dataset, model: str, register: str | bool = "auto",
                           noise: Noise = LASER_TRACKER):
    """Error model ``model`` around the nominal geometry, its base registered to the data in
    closed form when the model has base parameters or is ``poe60`` (``register="auto"``).

    With measured targets the measurement frame and the unknown target placements are estimated
    together in closed form (:mod:`iwr_calib.calibrate.target_registration`) and the model gains
    the targets' parameters.  Returns ``(error_model, nominal_geometry, registered)``.
    """
    nominal = robot.geometry
    if data.targets is not None:
        from iwr_calib.calibrate.target_registration import register_targets
        from iwr_calib.measure.targets import with_targets

        tg = data.targets.targets
        nominal = with_targets(nominal, tg)
        do_register = register != False  # noqa: E712  (auto or True)
        if do_register:
            base, P = register_targets(nominal, data, noise)
            P = np.array([t.placement if t.known else P[k] for k, t in enumerate(tg)])
            nominal = nominal.copy(base=base, targets=P)
        return EM.make_error_model(model, nominal, robot.config), nominal, do_register
    em = EM.make_error_model(model, nominal, robot.config)
    has_base = any(p.element == "base" for p in em.parameters)
    do_register = (has_base or model == "poe60") if register == "auto" else bool(register)
    if do_register:
        from iwr_calib.calibrate.target_registration import registered_nominal

        nominal = registered_nominal(robot.geometry, data, noise)
        em = em.with_nominal(nominal)
    return em, nominal, do_register


def target_prior_and_fixed(em: EM.ErrorModel, data: Dataset) -> tuple[np.ndarray | None, list[int]]:
    """Prior std per parameter from the targets' ``std`` (inf = none) and the indices of known targets."""
    if data.targets is None:
        return None, []
    std = np.full(em.n, np.inf)
    fixed = []
    for t in data.targets.targets:
        for j, p in enumerate(em.parameters):
            if p.element != t.name:
                continue
            if t.known:
                fixed.append(j)
            elif t.std is not None:
                std[j] = t.std[1] if p.unit == "rad" else t.std[0]
    return (std if np.isfinite(std).any() else None), fixed


def idle_joint_notes(em: EM.ErrorModel, data: Dataset) -> dict:
    """Why some parameters cannot act on these data: joints that never move, POE normalisation."""
    notes = {}
    idle = {f"q{k + 1}" for k in range(4) if np.ptp(data.q[:, k]) == 0}
    for p in em.parameters:
        if p.element in idle:
            notes[p.name] = f"joint {p.element} never moves in these data"
        elif p.kind == "twist":
            notes[p.name] = "only the unit axis of a twist matters: the model normalises this component away"
    return notes
