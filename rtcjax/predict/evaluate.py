"""What the data itself says help is worth: the measured gain beside the one the predictors bid with.

PGF bids with the predicted gain φ_auto − φ_human (`rtcjax.predict.train.Gain`). This module measures that gain
in the generated data, without a model: the cost change over ``horizon`` iterations (target − current total) of
the helped rows (φ_human) against that of the autonomous rows (φ_auto) **from the same current total cost**,
matched by bins of it. A positive gain: help lowered the cost more than autonomy did from the same level.

It is a matched comparison, not a counterfactual: help came at local minima and sampled iterations, so helped rows
are a selection (robots that were stuck). A gain that stays negative in every bin and at every horizon still says
that, on these problems, the operator's help did not lower the cost within the horizon.
"""

from __future__ import annotations

import numpy as np

from .features import NOW, Dataset


def current_total(ds: Dataset) -> np.ndarray:
    """(M,) total cost c_d + c_f + c_b at iteration i of each row."""
    return ds.x[:, NOW].sum(axis=1)


def measured_gain(auto: Dataset, human: Dataset, bins: int = 5) -> list[dict]:
    """Per bin of the helped rows' current total cost (``bins`` quantiles of it): its range ``lo``–``hi``, the rows
    of each kind in it (``n_auto``, ``n_human``), their mean cost change over the horizon (``change_auto``,
    ``change_human``) and ``gain`` = change_auto − change_human (None where a kind has no row in the bin)."""
    if bins < 1:
        raise ValueError(f"bins must be ≥ 1, got {bins}")
    if len(human.y) == 0:
        return []
    ca, ch = current_total(auto), current_total(human)
    da, dh = auto.y - ca, human.y - ch
    edges = np.quantile(ch, np.linspace(0.0, 1.0, bins + 1))
    out = []
    for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        last = b == bins - 1   # the top edge belongs to the last bin only
        mh = (ch >= lo) & ((ch <= hi) if last else (ch < hi))
        ma = (ca >= lo) & ((ca <= hi) if last else (ca < hi))
        a = float(da[ma].mean()) if ma.any() else None
        h = float(dh[mh].mean()) if mh.any() else None
        out.append({"lo": float(lo), "hi": float(hi), "n_auto": int(ma.sum()), "n_human": int(mh.sum()),
                    "change_auto": a, "change_human": h, "gain": None if a is None or h is None else a - h})
    return out


__all__ = ["current_total", "measured_gain"]
