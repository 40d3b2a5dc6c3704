"""p50 of every wbc bench row, this tree against 15af133, two interleaved runs each (run from this folder)."""
import json, statistics as st
def rows(path):
    d = json.load(open(path)); out = {}
    for r in d.get("rows", []) + d.get("floating_base_rows", []):
        key = (r.get("stack"), r.get("solver"), r.get("warm_start", r.get("warm")))
        p50 = r.get("p50_us") or r.get("median_us") or r.get("step_us_p50")
        out[key] = p50
    return out
old = [rows(f"bench-15af133-run{i}.json") for i in (1, 2)]
new = [rows(f"bench-this-tree-run{i}.json") for i in (1, 2)]
keys = [k for k in new[0] if k in old[0]]
worst = 0
for k in keys:
    o = [r[k] for r in old if r.get(k)]; n = [r[k] for r in new if r.get(k)]
    if not o or not n: continue
    ratio = st.mean(n) / st.mean(o); worst = max(worst, ratio)
    print(f"{k[0]:16s} {k[1]:12s} {str(k[2]):6s} old {', '.join(f'{x:.1f}' for x in o):16s} new {', '.join(f'{x:.1f}' for x in n):16s} ratio {ratio:.2f}")
print("worst", round(worst, 2))
print("only new:", [k for k in new[0] if k not in old[0]])
