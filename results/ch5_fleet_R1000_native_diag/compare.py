"""Per order: (success, iterations, restarts, request endings: r request, w withdrawn, a answered) of each run
that differs; see never_answered.py."""
import json, sys
from pathlib import Path
root = Path(sys.argv[1])
def load(pl):
    ev = [json.loads(x) for x in open(root / pl / "events.jsonl")]
    outs = {e["order"]: e for e in ev if e["type"] == "outcome"}
    req = {}
    for e in ev:
        if e["type"] in ("request", "refused", "withdrawn", "answer"):
            req.setdefault(e.get("order"), []).append(e["type"][0])
    return outs, req
runs = {pl: load(pl) for pl in sys.argv[2].split(",")}
orders = sorted(next(iter(runs.values()))[0])
diff = 0
for o in orders:
    row = {pl: (r[0][o]["success"], r[0][o]["iterations"], r[0][o]["restarts"], "".join(r[1].get(o, []))[:30]) for pl, r in runs.items()}
    vals = [(v[0], v[1]) for v in row.values()]
    if len(set(vals)) > 1:
        diff += 1
        print(o, row)
print("orders differing:", diff, "of", len(orders))
for pl, r in runs.items():
    print(pl, sum(x["success"] for x in r[0].values()), "success;", sum(x["iterations"] for x in r[0].values()), "iterations")
