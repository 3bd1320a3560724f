"""Convert FIGAROH's example CSVs to iwr-calib's serial CSV format (run from anywhere).

* ``ur10_calibration.csv`` (columns ``x1,y1,z1,phix1,phiy1,phiz1`` + joints; ``phi`` = roll-pitch-yaw,
  FIGAROH's convention, ``pin.rpy.rpyToMatrix``) -> ``ur10_pose.csv`` (``x1,y1,z1,qx1,qy1,qz1,qw1``);
* ``tiago_qualysis_base_hand_calibration.csv`` (4 markers ``xk,yk,zk`` + torso and arm joints) ->
  ``tiago_marker1.csv`` (marker 1 only, the marker of FIGAROH's TIAGo example).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
UR10_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
               "wrist_3_joint"]
TIAGO_JOINTS = ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)]


def _write(path: Path, header: list[str], rows: list[list[str]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def main() -> None:
    rows = list(csv.DictReader(open(HERE / "ur10_calibration.csv", newline="")))
    out = []
    for r in rows:
        R = pin.rpy.rpyToMatrix(np.array([float(r[k]) for k in ("phix1", "phiy1", "phiz1")]))
        quat = pin.Quaternion(R).coeffs()
        out.append([r[j] for j in UR10_JOINTS] + [r["x1"], r["y1"], r["z1"]] + [repr(float(v)) for v in quat])
    _write(HERE / "ur10_pose.csv", UR10_JOINTS + ["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"], out)
    rows = list(csv.DictReader(open(HERE / "tiago_qualysis_base_hand_calibration.csv", newline="")))
    _write(HERE / "tiago_marker1.csv", TIAGO_JOINTS + ["x1", "y1", "z1"],
           [[r[j] for j in TIAGO_JOINTS] + [r["x1"], r["y1"], r["z1"]] for r in rows])


if __name__ == "__main__":
    main()
