"""How each help request of a fleet event log ended (events of `rtcjax.fleet.warehouse.EventLog`).

A robot's request (event ``request``; under PGF, a bid) ends in one of three ways: ``answer`` (an operator answered
it), ``refused`` (a PGF bid that lost its bidding window), ``withdrawn`` (its robot found a feasible plan, or its
order ended, while the request queued). If the log ends first, the request stays ``open``. An order has at most one
request open at a time, so each ending closes its order's open request, in log order. Iteration numbers are not
matched: a robot that plans on while it bids (``plan_while_queued``) is iterations past its bid when the window
closes, and logs written before this module existed gave a refused bid the window's closing iteration. A request
still open when its order asks again (an order a resumed run restarted) stays open.
"""

from __future__ import annotations

from typing import Iterable

ENDINGS = {"answer": "answered", "refused": "refused", "withdrawn": "withdrawn"}


def request_endings(events: Iterable[dict]) -> list[tuple[dict, str]]:
    """[(request event, "answered" | "refused" | "withdrawn" | "open")] of ``events``, in log order."""
    out: list[list] = []
    open_: dict[int, int] = {}
    for e in events:
        t = e["type"]
        if t == "request":
            open_[e["order"]] = len(out)
            out.append([e, "open"])
        elif t in ENDINGS and e.get("order") in open_:
            out[open_.pop(e["order"])][1] = ENDINGS[t]
    return [(e, s) for e, s in out]


__all__ = ["ENDINGS", "request_endings"]
