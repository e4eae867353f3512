import itertools
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture
def data_dir() -> Path:
    return DATA


def brute_force_optimum(instance):
    """Cheapest tour by enumerating every (q_I, q_P) with the fixed pair leading.

    Written independently of the solver: the tour is start, q_I[1], q_P[1], ...,
    goal, and its cost is summed straight from coordinates.
    """
    n = instance.n
    I, P = instance.item_xy, instance.place_xy
    best, arg = np.inf, None
    for qi in itertools.permutations(range(n)):
        for qp in itertools.permutations(range(n)):
            pts = [instance.start]
            for i, p in zip(qi, qp):
                pts += [I[i], P[p]]
            pts.append(instance.goal)
            pts = np.array(pts)
            c = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
            if c < best:
                best, arg = c, (qi, qp)
    return best, arg
