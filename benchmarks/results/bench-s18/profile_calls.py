"""The Python calls of one ``wbc bench`` row by function, for comparing two trees (deterministic counts).

From a tree's root with its PYTHONPATH: ``python profile_calls.py OUT.json`` (kept out of the repository: 140 kB) profiles
``wbc bench --stacks osc --solvers daqp-native --steps 2000 --json --no-progress`` (the row and its
``jt`` row: 4000 runner steps) and writes the total and each function's call count, the tree's
prefix stripped; ``python profile_calls.py --diff OLD.json NEW.json`` prints the functions whose
count changed by 1000 or more (NEW minus OLD).
"""
import cProfile
import contextlib
import io
import json
import pstats
import re
import sys

if sys.argv[1] == "--diff":
    a, b = (json.load(open(p)) for p in sys.argv[2:4])
    print(f"total {a['total']} -> {b['total']} ({b['total'] - a['total']:+d})")
    for key in sorted(set(a["funcs"]) | set(b["funcs"]), key=lambda k: b["funcs"].get(k, 0) - a["funcs"].get(k, 0)):
        old, new = a["funcs"].get(key, 0), b["funcs"].get(key, 0)
        if abs(new - old) >= 1000 and "built-in method __new__" not in key:  # (its key holds an address)
            print(f"{new - old:+8d} {old:7d} {new:7d} {key}")
    sys.exit(0)
from wbc.apps.cli import main

profile = cProfile.Profile()
with contextlib.redirect_stdout(io.StringIO()):
    profile.runcall(main, ["bench", "--stacks", "osc", "--solvers", "daqp-native", "--steps", "2000", "--json",
                           "--no-progress"])
stats = pstats.Stats(profile)
funcs: dict[str, int] = {}
for (path, _line, name), (_cc, calls, _tt, _ct, _callers) in stats.stats.items():
    key = f"{re.sub(r'^/work/(wt-[^/]+|main)/(src/)?', '', path)}:{name}"
    funcs[key] = funcs.get(key, 0) + calls
json.dump({"total": stats.total_calls, "funcs": funcs}, open(sys.argv[1], "w"), indent=0, sort_keys=True)
print(stats.total_calls)
