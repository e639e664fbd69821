"""The planar model's support friction against free-jointed objects on a floor."""

from __future__ import annotations

import numpy as np
import pytest

from rtcjax.dynamics.calibration import compare_push, push_cases
from rtcjax.scene import layout, physics


def _errors():
    out = {"cylinder": [], "box": []}
    for case in push_cases():
        planar, real = compare_push(case)
        out[case.obj.shape].append(np.hypot(*(planar[:2] - real[:2])))
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def errors():
    return _errors()


def test_pushed_objects_end_where_free_jointed_ones_do(errors):
    """Final object position after straight and off-centre pushes in 5 directions."""
    cyl, box = errors["cylinder"], errors["box"]
    assert cyl.mean() < 0.01 and cyl.max() < 0.02, cyl.round(3)
    assert box.mean() < 0.02 and box.max() < 0.04, box.round(3)


def test_per_axis_coulomb_alone_is_measurably_worse(errors, monkeypatch):
    """The naive model (all of mu*m*g as per-axis joint friction) lets pushed
    objects stick to the fingers; the calibrated mix must beat it clearly."""
    monkeypatch.setattr(physics, "COULOMB_FRACTION", 1.0)
    naive = _errors()
    assert naive["cylinder"].mean() > 3 * errors["cylinder"].mean()
    assert naive["box"].mean() > 1.5 * errors["box"].mean()


def test_support_friction_scales_with_mass_and_mu():
    o = layout.PARKED["cylinder"]
    f1 = physics.support_friction(o)
    from dataclasses import replace

    f2 = physics.support_friction(replace(o, mass=2 * o.mass))
    f3 = physics.support_friction(replace(o, friction=2 * o.friction))
    np.testing.assert_allclose(f2, 2 * np.array(f1))
    np.testing.assert_allclose(f3, 2 * np.array(f1))
    # Coulomb + viscous parts give mu*m*g at the slip speed
    fl, dl, _, _ = f1
    assert fl + dl * physics.SLIP_SPEED == pytest.approx(o.friction * o.mass * physics.GRAVITY)
