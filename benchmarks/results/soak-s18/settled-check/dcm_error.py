import sys, numpy as np
from wbc.apps.runner import Hook
from wbc.apps.legged_soak import legged_soak
seed, dur, lo, hi = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
errs = []
class H(Hook):
    def after(self, runner, k, t, q, v, tau, compute_us):
        last = runner.controller.last
        if last is not None and t > 1.5:
            errs.append(float(np.hypot(*(last.dcm - last.dcm_ref))))
log = legged_soak('g1', 'walk', dur, seed, hooks=[H()], force_range=(lo, hi))
e = np.array(errs)
print(f"seed {seed} {dur} s, pushes {lo}-{hi} N: DCM error p50 {np.median(e)*1000:.1f} mm, p99 {np.percentile(e,99)*1000:.1f} mm, max {e.max()*1000:.1f} mm, share over 2 cm {np.mean(e > 0.02):.4f}, falls {log.metrics()['falls']}")
