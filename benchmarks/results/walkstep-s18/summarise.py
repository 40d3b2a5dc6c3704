"""Print the g1-walk rows of the interleaved bench runs here (bench-{main,walkstep}-run{N}.json)."""
import json
import sys
from pathlib import Path

here = Path(__file__).parent
prefix = sys.argv[1] if len(sys.argv) > 1 else "bench"
for path in sorted(here.glob(f"{prefix}-*-run*.json"), key=lambda p: (p.stem.split("-run")[1], p.stem)):
    r = [x for x in json.loads(path.read_text())["floating_base_rows"] if x["stack"] == "g1-walk"][0]
    print(f"{path.stem:24s} walker p50 {r['walker_p50_us']:5.0f} CPU p99 {r['walker_cpu_p99_us']:5.0f} | controller p50 "
          f"{r['p50_us']:4.0f} CPU p99 {r['cpu_p99_us']:4.0f} | fell {r['fell']} qp_failures {r['qp_failures']} "
          f"paths {({k: round(v, 3) for k, v in r['path_share'].items()})}")
