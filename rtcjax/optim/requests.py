"""How each help request of a fleet event log ended (events of `rtcjax.fleet.warehouse.EventLog`).

A robot's request (event ``request``; under PGF, a bid) ends in one of three ways: ``answer`` (an operator answered
it), ``refused`` (a PGF bid that lost its bidding window), ``withdrawn`` (its robot found a feasible plan, or its
order ended, while the request queued). If the log ends first, the request stays ``open``. An order has at most one
request open at a time, so each ending closes its order's open request, in log order. Iteration numbers are not
matched: a robot that plans on while it bids (``plan_while_queued``) is iterations past its bid when the window
closes, and logs written before this module existed gave a refused bid the window's closing iteration. A request
still open when its order asks again (an order a resumed run restarted) stays open.

`final_attempts` drops the events of an order's attempts that a later part of a resumed run restarted from
scratch (the log's ``part`` events mark where each part began), so that an order's iterations, requests and knots
are those of one attempt: the one that finished, or the one the log ends in.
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


def final_attempts(events: Iterable[dict]) -> list[dict]:
    """``events`` less those of an order in a part before the last part in which the order has events.

    A part restarts each order it finds unfinished, and never runs an order it finds finished, so an order's events
    in its last part are one whole attempt. Events without an order (``operator``'s booked help, ``part``) are all
    kept: the help an aborted attempt got still took its operator's time. A log without ``part`` events (written
    before they existed) is one part: nothing is dropped.
    """
    events = list(events)
    part, parts, last = 0, [], {}
    for e in events:
        part += e["type"] == "part"
        parts.append(part)
        if e.get("order") is not None:
            last[e["order"]] = part
    return [e for e, p in zip(events, parts) if e.get("order") is None or last[e["order"]] == p]


__all__ = ["ENDINGS", "final_attempts", "request_endings"]
