#!/usr/bin/env python3
"""Grid over the planar support-friction constants against the 3-D free-joint model.

Prints, for each (Coulomb fraction, slip speed, torsion factor), the mean and max
final-position error (m) of 30 pushes (cylinder and box; 5 directions; 3 lateral
offsets) between the planar model and free-jointed objects on a floor.
"""

import itertools

import numpy as np

from rtcjax.dynamics.calibration import compare_push, push_cases
from rtcjax.scene import physics


def main():
    print("| coulomb fraction | slip speed m/s | torsion factor | cylinder mean / max (m) | box mean / max (m) |")
    print("|---:|---:|---:|---:|---:|")
    default = (physics.COULOMB_FRACTION, physics.SLIP_SPEED, physics.TORSION_FACTOR)
    for a, v, t in itertools.product((0.0, 0.2, 0.4, 1.0), (0.03, 0.05, 0.1), (0.67, 1.0)):
        physics.COULOMB_FRACTION, physics.SLIP_SPEED, physics.TORSION_FACTOR = a, v, t
        err = {"cylinder": [], "box": []}
        for c in push_cases():
            p, r = compare_push(c)
            err[c.obj.shape].append(np.hypot(*(p[:2] - r[:2])))
        mark = " (default)" if (a, v, t) == default else ""
        print(f"| {a}{mark} | {v} | {t} | {np.mean(err['cylinder']):.4f} / {np.max(err['cylinder']):.4f} "
              f"| {np.mean(err['box']):.4f} / {np.max(err['box']):.4f} |")
    physics.COULOMB_FRACTION, physics.SLIP_SPEED, physics.TORSION_FACTOR = default


if __name__ == "__main__":
    main()
