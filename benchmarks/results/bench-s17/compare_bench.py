"""p50 of every wbc bench row, this tree (speed) against 15af133: the median of the interleaved runs, and the ratio.

Run from this folder: ``python compare_bench.py`` (reads arm-*-run*.json and legged-*-run*.json).
"""
import glob
import json
import statistics as st


def rows(path):
    try:
        data = json.load(open(path))
    except ValueError:  # a run still being written
        return {}
    return {(r["stack"], r["solver"]): r for r in data.get("rows", []) + data.get("floating_base_rows", [])}


worst = 0.0
for kind in ("arm", "legged"):
    old = [r for f in sorted(glob.glob(f"{kind}-15af133-run*.json")) if (r := rows(f))]
    new = [r for f in sorted(glob.glob(f"{kind}-speed-run*.json")) if (r := rows(f))]
    if not old or not new:
        continue
    print(f"{kind}: {len(old)} runs of 15af133, {len(new)} of this tree, interleaved (old, new, old, new, ...)")
    for key in new[0]:
        n = [r[key]["p50_us"] for r in new if key in r and r[key].get("p50_us")]
        o = [r[key]["p50_us"] for r in old if key in r and r[key].get("p50_us")]
        extra = ""
        if key[0] == "osc-custom":
            osc = st.median(r[("osc", key[1])]["p50_us"] for r in new)
            user = st.median(r[key]["user_task_us"] for r in new)
            warm = st.median(r[key]["user_task_warm_us"] for r in new)
            extra = (f"  osc {osc:.1f}, user_task_us {user:.1f} (warm {warm:.1f}): target {osc + 1.5 * user:.1f}"
                     f"; hybrid share {st.median(r[key]['path_share'].get('hybrid', 0) for r in new):.3f}")
        if not o:
            print(f"  {key[0]:16s} {key[1]:12s} new {', '.join(f'{x:.1f}' for x in n)} (no old row){extra}")
            continue
        ratio = st.median(n) / st.median(o)
        worst = max(worst, ratio)
        # The row's p50 over the J^T law's timed right after each step in the same loop: free of the machine's
        # drift and of what the loop around the controller costs the caches (the J^T law pays it too).
        same = [[r[key].get("ratio_to_jt_same_states") for r in runs if key in r] for runs in (old, new)]
        same = [st.median(x) for x in same] if all(x and None not in x for x in same) else None
        print(f"  {key[0]:16s} {key[1]:12s} old {', '.join(f'{x:.1f}' for x in o):24s} new "
              f"{', '.join(f'{x:.1f}' for x in n):24s} median ratio {ratio:.3f}"
              + (f"   over the same-state J^T law: old {same[0]:.3f} new {same[1]:.3f}" if same else ""))
print(f"worst ratio {worst:.3f}")
