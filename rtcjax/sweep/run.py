"""The sweep driver: check the folder, hand the unfinished cells to an executor, report each as it ends.

A killed driver loses nothing: finished cells are on disk (``result.json``) and ``resume``
hands only the others to the executor again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .cells import run_cell, task
from .executors import Executor
from .spec import Spec
from .store import Store, read_result


@dataclass
class Outcome:
    cells: int            # in the spec
    skipped: int          # finished by an earlier part
    finished: int         # finished by this part
    failed: list          # (label, one-line error) of the cells that did not finish

    @property
    def complete(self) -> bool:
        return not self.failed and self.skipped + self.finished == self.cells


def prepare(spec: Spec, out: Path, resume: bool) -> Store:
    """Check ``out`` for ``spec`` (raises `SweepError`; nothing is written)."""
    store = Store(out)
    store.check(spec, resume)
    return store


def run_sweep(spec: Spec, store: Store, executor: Executor, echo: Callable[[str], None] = print,
              fn: Callable[[dict], dict] = run_cell) -> Outcome:
    """Run every unfinished cell of ``spec`` into ``store`` on ``executor``; ``echo`` hears one line per cell."""
    with store.lock():
        store.create(spec)
        todo = [c for c in spec.cells if read_result(store.cell_dir(c.key)) is None]
        outcome = Outcome(len(spec.cells), len(spec.cells) - len(todo), 0, [])
        echo(f"{len(spec.cells)} cells, {outcome.skipped} finished before, {len(todo)} to run on {executor.describe()}")
        n = outcome.skipped
        for t, res in executor.run(fn, [task(c, store.cell_dir(c.key).resolve()) for c in todo]):
            label = t["cell"]["label"]
            if isinstance(res, BaseException):
                outcome.failed.append((label, one_line(res)))
                echo(f"[failed] {t['cell']['key']} {label}: {one_line(res)}")
                continue
            n += 1
            outcome.finished += 1
            echo(f"[{n}/{len(spec.cells)}] {t['cell']['key']} {label}: {verdict(res)}")
        return outcome


def verdict(res: dict) -> str:
    """A finished cell in a few words."""
    o = res["orders"]
    ok = sum(bool(x["success"]) for x in o)
    att = f", attempt {res['attempts']}" if res["attempts"] > 1 else ""
    what = f"{ok}/{len(o)} orders fulfilled" if res["kind"] == "warehouse" else ("solved" if ok else f"not solved ({o[0]['failure']})")
    return f"{what}; {res['wall_s_last_attempt']:.1f} s wall on {res['host']}{att}"


def one_line(e: BaseException) -> str:
    """An error in one line: a Ray task error's cause, else the exception's first line."""
    cause = getattr(e, "cause", None)
    if isinstance(cause, BaseException):
        e = cause
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0] if text else ''}".rstrip(": ")


__all__ = ["Outcome", "prepare", "run_sweep", "verdict", "one_line"]
