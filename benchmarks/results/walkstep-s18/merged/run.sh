#!/bin/sh
# g1-walk before the walker-step cut (6aa71a1, the soaks' worktree) and on merged main, interleaved, normal
# priority (two soaks at nice 19 beside it); `uptime` after each run. From this folder.
PY=/work/main/.venv/bin/python
HERE=$(pwd)
OLD=/work/wt-soak18
B='import sys; from wbc.apps.cli import main; sys.exit(main())'
: > load.txt
for i in 1 2 3; do
  (cd $OLD && PYTHONPATH=$OLD/src $PY -c "$B" bench --stacks g1-walk --solvers daqp-native --json --no-progress > $HERE/before-run$i.json)
  echo "before-run$i $(uptime)" >> load.txt
  (cd /work/main && PYTHONPATH=/work/main/src $PY -c "$B" bench --stacks g1-walk --solvers daqp-native --json --no-progress > $HERE/after-run$i.json)
  echo "after-run$i $(uptime)" >> load.txt
done
