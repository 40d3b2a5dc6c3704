"""How often the level-by-level path's stacking test claims independent rows, and whether it is ever wrong.

``wbc.kernels.hierarchy.surely_independent_rows(E, 1e-9)`` must be sufficient for
s_min > 1e-9 max(s_max, 1): every claim is checked against numpy's singular values.
Two draws, as ``tests/test_fast_path.py`` makes them (7 columns, 1 to 7 rows):

* ``test``: every singular value log-uniform in [1e-12, 1e3];
* ``band``: s_min / s_max log-uniform in [1e-12, 1e-8], where round-off decides.

Prints, per draw, the matrices whose rows are independent, the share of them the test proves
(the rest go to an SVD) and the false claims. Run it from a worktree of an older commit
(``PYTHONPATH=that/tree python benchmarks/independence_claims.py``) to compare.

``--gram`` checks the other, Gram-based test the compiled step's prefix decomposition uses
(``surely_well_conditioned(E Eᵀ, 1e-14)``, sufficient for s_min > 1e-7 s_max) on its own band,
s_min / s_max log-uniform in [3e-9, 3e-7], with 7 and with 40 columns::

    python benchmarks/independence_claims.py [--draws 100000] [--seed 1] [--gram]
"""

from __future__ import annotations

import argparse

import numpy as np

from wbc.kernels.hierarchy import surely_independent_rows, surely_well_conditioned


def draw(rng: np.random.Generator, band: bool) -> np.ndarray:
    """One matrix of the draw (see the module's docstring)."""
    m = int(rng.integers(2 if band else 1, 8))
    if band:
        top = 10.0 ** rng.uniform(-3.0, 3.0)
        ratio = 10.0 ** rng.uniform(-12.0, -8.0)
        s = np.sort(np.concatenate([[top, top * ratio], top * 10.0 ** rng.uniform(np.log10(ratio), 0.0, m - 2)]))[::-1]
    else:
        s = np.sort(10.0 ** rng.uniform(-12.0, 3.0, m))[::-1]
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((7, 7)))
    return U @ np.diag(s) @ V[:m]


def gram_claims(draws: int, seed: int) -> None:
    """The Gram-based test's false claims in its band (see the module's docstring)."""
    rng = np.random.default_rng(seed)
    for n in (7, 40):
        claimed = false = 0
        for _ in range(draws // 2):
            m = int(rng.integers(2, 8))
            top, ratio = 10.0 ** rng.uniform(-3.0, 3.0), 10.0 ** rng.uniform(-8.5, -6.5)
            s = np.sort(np.concatenate([[top, top * ratio], top * 10.0 ** rng.uniform(np.log10(ratio), 0.0, m - 2)]))
            U, _ = np.linalg.qr(rng.standard_normal((m, m)))
            V, _ = np.linalg.qr(rng.standard_normal((n, n)))
            E = U @ np.diag(s[::-1]) @ V[:m]
            if surely_well_conditioned(E @ E.T, 1e-14):
                claimed += 1
                truth = np.linalg.svd(E, compute_uv=False)
                false += not truth[-1] > 1e-7 * truth[0]
        print(f"gram, {n} columns: {draws // 2} drawn, {claimed} claimed well-conditioned, {false} false claims")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--gram", action="store_true", help="check the Gram-based test instead")
    args = parser.parse_args(argv)
    if args.gram:
        gram_claims(args.draws, args.seed)
        return
    for band in (False, True):
        rng = np.random.default_rng(args.seed)
        independent = proven = false = 0
        worst = np.inf
        for _ in range(args.draws):
            E = draw(rng, band)
            s = np.linalg.svd(E, compute_uv=False)
            holds = bool(s[-1] > 1e-9 * max(s[0], 1.0))
            independent += holds
            if surely_independent_rows(E, 1e-9):
                proven += 1
                if not holds:
                    false += 1
                    worst = min(worst, s[-1] / max(s[0], 1.0))
        name = "band" if band else "test"
        print(f"{name}: {args.draws} drawn, {independent} independent, {proven} proven "
              f"({proven / max(independent, 1):.4f} of them), {false} false claims"
              + (f" (s_min / max(s_max, 1) down to {worst:.2g})" if false else ""))


if __name__ == "__main__":
    main()
