"""Full-precision MJCF text of an `MjSpec`.

``MjSpec.to_xml`` prints numbers with 6 significant digits, so a model loaded
back from its XML differs from the compiled spec (start poses up to 5e-7 m,
damping, torsional friction) and, chaotic contact being what it is, drifts
from it over a few hundred steps. `restore_precision` puts the spec's exact
values back.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np


def restore_precision(text: str, spec: mujoco.MjSpec) -> str:
    """Give the numbers of an exported model back the precision the engine's model has.

    ``MjSpec.to_xml`` prints numbers with 6 significant digits (``%g``): the
    start keyframe (the scene's object poses, up to 5e-7 m off), the finger
    damping 2*sqrt(kp*m), a box's torsional friction … would differ from the
    model the engine runs. For every named element (geom, joint, body, site,
    actuator, keyframe) each number that is the ``%g`` rounding of the spec's
    value is rewritten at round-trip precision; anything else is left as is.
    """
    getters = {"geom": spec.geom, "joint": spec.joint, "body": spec.body, "site": spec.site, "key": spec.key,
               "general": spec.actuator, "motor": spec.actuator, "position": spec.actuator, "velocity": spec.actuator}

    def floats(value):
        if isinstance(value, float):
            return [value]
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            return value.ravel().tolist()
        if type(value).__name__ == "MjDoubleVec":  # e.g. a keyframe's qpos
            return [float(v) for v in value]
        return None

    def attribute(obj, m: re.Match) -> str:
        ref = floats(getattr(obj, m.group(1), None))
        tokens = m.group(2).split()
        if ref is None or not tokens or len(tokens) > len(ref):
            return m.group(0)
        try:
            if any(float(t) != float("%g" % v) for t, v in zip(tokens, ref)):
                return m.group(0)
        except ValueError:
            return m.group(0)
        return f'{m.group(1)}="{" ".join(repr(float(v)) for v in ref[: len(tokens)])}"'

    def element(m: re.Match) -> str:
        name = re.search(r'\bname="([^"]*)"', m.group(2))
        get = getters.get(m.group(1))
        obj = get(name.group(1)) if get and name else None
        if obj is None:
            return m.group(0)
        attrs = re.sub(r'\b(\w+)="([^"]*)"', lambda a: attribute(obj, a), m.group(2))
        return f"<{m.group(1)}{attrs}>"

    return re.sub(r"<(\w+)\b([^>]*)>", element, text)
