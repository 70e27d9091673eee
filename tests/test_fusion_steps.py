"""The fusion engine's compiled Step 3 helpers against plain numpy forms of docs/fusion.md."""

from __future__ import annotations

import numpy as np
import pytest

from slipslide.engine.fusion import supported


def runs_by_numpy(x: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff((x != 0).astype(np.int8), prepend=0, append=0)
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def supported_by_numpy(flags_b: np.ndarray, flags_f: np.ndarray) -> np.ndarray:
    """Rule 4: a backward run of exclusions overlapping no forward one is cleared."""
    out = flags_b.copy()
    for i in range(flags_b.shape[0]):
        ex_b, ex_f = (flags_b[i] & 2) == 0, (flags_f[i] & 2) == 0
        for a, b in runs_by_numpy(ex_b.astype(np.int8)):
            if not ex_f[a : b + 1].any():
                out[i, a : b + 1] = (flags_b[i, a : b + 1] & 4) | 2
    return out


@pytest.mark.parametrize("seed", range(20))
def test_the_backward_pass_only_extends_what_the_forward_pass_found(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, N = int(rng.integers(1, 5)), int(rng.integers(1, 400))

    def flags() -> np.ndarray:
        # excluded (bit 1 clear) in runs; bits 0 and 2 at random
        ex = np.repeat(rng.random(N // 10 + 1) < 0.3, 10)[:N]
        return ((~ex) * 2 | rng.integers(0, 2, N) | rng.integers(0, 2, N) * 4).astype(np.int8)

    flags_b = np.array([flags() for _ in range(n)])
    flags_f = np.array([flags() for _ in range(n)])
    expected = supported_by_numpy(flags_b, flags_f)
    supported(flags_b, flags_f)
    np.testing.assert_array_equal(flags_b, expected)
