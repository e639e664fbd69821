"""The sweep folder: the spec it runs, one folder per cell, results written atomically.

```
sweep/
  spec.toml            the spec as given (first part)
  spec.json            its canonical form: kind, name, resources, every cell (key, label, config)
  .lock                held by the driver while it runs (two drivers never share a sweep)
  cells/<key>/
    attempts.jsonl     one line per attempt at the cell (attempt, host, pid, started), fsynced
    run/               warehouse cells: the warehouse run folder (events.jsonl, summary.json, report.md, …)
    result.json        written last, atomically (tmp + fsync + rename): the cell is finished
    .lock              held by the process running the cell
```

A cell is finished exactly when its ``result.json`` exists and parses; the aggregate reads one
result per key, so a cell is never counted twice, whichever attempt finished it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .spec import Spec

SCHEMA = 1
RESULT = "result.json"


class SweepError(ValueError):
    """A sweep folder that cannot be used as asked (another sweep's, no sweep, locked); one line."""


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so a reader sees the old file or the whole new one: tmp, fsync, rename, fsync dir."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def append_line(path: Path, obj: dict) -> None:
    """Append one JSON line to ``path`` and fsync it."""
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(obj) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_result(folder: Path) -> dict | None:
    """The finished cell's result in ``folder``, or None while it is unfinished."""
    try:
        return json.loads((Path(folder) / RESULT).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def lock(path: Path, wait: bool, busy: str):
    """An exclusive flock on ``path`` (an open file: close it to let go); ``wait=False`` raises `SweepError(busy)`."""
    import fcntl

    f = open(path, "a")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except OSError:
        f.close()
        raise SweepError(busy) from None
    return f


class Store:
    """The sweep folder ``out``."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.cells = self.out / "cells"

    def cell_dir(self, key: str) -> Path:
        return self.cells / key

    def spec_json(self) -> dict | None:
        p = self.out / "spec.json"
        if not p.exists():
            return None
        try:
            d = json.loads(p.read_text())
            if d.get("schema") != SCHEMA:
                raise SweepError(f"{p}: sweep schema {d.get('schema')!r}, this rtcjax reads {SCHEMA}")
            return d
        except (OSError, json.JSONDecodeError) as e:
            raise SweepError(f"{p}: not a sweep spec ({e})") from None

    def check(self, spec: Spec, resume: bool) -> None:
        """Refuse, before anything is written, a fresh sweep into a used folder or a resume of another spec."""
        old = self.spec_json()
        if not resume:
            if old is not None:
                raise SweepError(f"{self.out} already holds a sweep; pass --resume to continue it, or another --out")
            if self.out.exists() and not self.out.is_dir():
                raise SweepError(f"--out {self.out}: not a folder")
            return
        if old is None:
            raise SweepError(f"--resume: {self.out} holds no sweep (no spec.json)")
        mine = spec.identity()
        theirs = {"kind": old["kind"], "cells": sorted(c["key"] for c in old["cells"])}
        if mine != theirs:
            gone = len(set(theirs["cells"]) - set(mine["cells"]))
            new = len(set(mine["cells"]) - set(theirs["cells"]))
            what = f"kind {old['kind']} ≠ {spec.kind}" if mine["kind"] != theirs["kind"] else \
                f"{new} cells not in it, {gone} of its cells not in this spec"
            raise SweepError(f"--resume: {self.out} holds another sweep ({what})")

    def create(self, spec: Spec) -> None:
        try:
            self.cells.mkdir(parents=True, exist_ok=True)
            if not (self.out / "spec.toml").exists():
                write_atomic(self.out / "spec.toml", spec.source)
            write_atomic(self.out / "spec.json", json.dumps(spec.to_json(), indent=1))
        except OSError as e:
            raise SweepError(f"{self.out}: cannot write ({e.strerror or e})") from None

    def lock(self):
        self.out.mkdir(parents=True, exist_ok=True)
        return lock(self.out / ".lock", wait=False, busy=f"{self.out}: another rtc sweep is running this sweep")

    def results(self) -> dict[str, dict]:
        """key → result of every finished cell of the sweep's spec."""
        spec = self.spec_json()
        if spec is None:
            raise SweepError(f"{self.out} holds no sweep (no spec.json)")
        out = {}
        for c in spec["cells"]:
            r = read_result(self.cell_dir(c["key"]))
            if r is not None and r.get("key") == c["key"]:
                out[c["key"]] = r
        return out


__all__ = ["Store", "SweepError", "write_atomic", "append_line", "read_result", "lock", "RESULT"]
