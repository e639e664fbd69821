"""The PGF allocator's bidding windows in simulated time (thesis §5.4.2, Algorithm 8).

A bid (robot, t, gain) at simulated time t (s, on its robot's timeline) joins the open
window whose span [open, close] holds t, or opens a window [t, t + window_s]. A window
is *due* once no robot that could still bid is earlier than its close (the driver passes
that horizon); then the highest gain in it wins the operator and every other bidder is
refused and plans on. Every bidder waited from its bid to the close (the thesis's
robots wait t_window for others to join) — unless no other robot is left to join (a
fleet of one): then the window closes at its last bid. Bids are only made above the planner's
threshold or at a local minimum (`rtcjax.optim.step`), so a lone local-minimum robot
wins its own window. With operator teams (`rtcjax.fleet.solve.OperatorPool`) each team
bids for its own operator: a bid joins only a window of its robot's ``team``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Window:
    open_s: float
    close_s: float
    bids: dict = field(default_factory=dict)   # robot -> (t, gain)
    team: int = 0                              # the operator team the window bids for


@dataclass(frozen=True)
class Outcome:
    """A closed window: ``winner`` gets the operator at ``close_s``; ``waits`` {robot: s waited} of every bidder."""

    close_s: float
    winner: int
    losers: tuple
    waits: dict


class Bidding:
    """Open windows of bids; `bid` adds one, `due` closes the windows no robot can still join."""

    def __init__(self, window_s: float = 2.0):
        if not window_s >= 0:
            raise ValueError(f"window: need a non-negative number of seconds, got {window_s}")
        self.window_s = float(window_s)
        self.windows: list[Window] = []

    def bidding(self) -> set:
        """Robots whose bid waits in an open window."""
        return {r for w in self.windows for r in w.bids}

    def teams(self) -> list[int]:
        """The teams with an open window, in order."""
        return sorted({w.team for w in self.windows})

    def bid(self, robot: int, t: float, gain: float, team: int = 0) -> Window:
        """Robot ``robot`` (of ``team``) bids ``gain`` at simulated time ``t``; returns the window it joined or opened."""
        for w in self.windows:
            if w.team == team and w.open_s <= t <= w.close_s:
                w.bids[robot] = (t, gain)
                return w
        w = Window(t, t + self.window_s, {robot: (t, gain)}, team)
        self.windows.append(w)
        return w

    def withdraw(self, robot: int) -> None:
        """Drop ``robot``'s bid (it no longer needs help); a window left without bids is dropped too."""
        for w in list(self.windows):
            if w.bids.pop(robot, None) is not None and not w.bids:
                self.windows.remove(w)

    def due(self, horizon_s: float, alone: bool = False, team: int | None = None) -> list[Outcome]:
        """Close every window (of ``team``; None: of every team) whose close is at or before ``horizon_s`` (the
        earliest time a robot outside the windows could still bid; +inf when none can), earliest close first.

        ``alone``: no robot outside the windows is left at all (a fleet of one, or the last order running):
        nobody can join, so each window closes at its last bid instead of waiting out its span, as soon as the
        horizon (robots that plan on through their windows learn the outcome on their own timelines) has passed
        that bid.
        """
        out = []
        for w in sorted(self.windows, key=lambda w: w.close_s):
            close = max(t for t, _ in w.bids.values()) if alone else w.close_s
            if close > horizon_s or (team is not None and w.team != team):
                continue
            self.windows.remove(w)
            w.close_s = close
            winner = min(w.bids, key=lambda r: (-w.bids[r][1], w.bids[r][0], r))
            out.append(Outcome(w.close_s, winner, tuple(sorted(set(w.bids) - {winner})),
                               {r: max(0.0, w.close_s - t) for r, (t, _) in w.bids.items()}))
        return out


__all__ = ["Bidding", "Window", "Outcome"]
