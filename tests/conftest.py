import itertools
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture
def data_dir() -> Path:
    return DATA


def certified_like_exact(instance):
    """``auto``'s certify route (no LP-PPR, so certification does the work) proves the ``exact`` method's optimum.

    Returns the certify route's result, for the caller's checks of what it used.
    """
    from jra_jax.solve import solve
    from jra_jax.tour import validate

    exact = solve(instance, "exact")
    res = solve(instance, route="certify", lp_ppr="")
    validate(res.tour, instance)
    assert exact.status == res.status == "optimal"
    assert res.cost == pytest.approx(exact.cost, rel=1e-9)
    return res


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


def brute_force_general(load, empty):
    """Cheapest directed tour by enumeration, straight from the two cost matrices.

    ``load[i][j]`` carries item i to placeholder j, ``empty[j][i]`` moves empty
    from placeholder j to item i; index n is the rest position on both sides
    and ``inf`` forbids an arc. The tour is start → q_I[0] → q_P[0] → … →
    q_P[n-1] → goal → start. Returns (cost, (q_I, q_P)), cost inf if no tour.
    """
    load, empty = np.asarray(load, float), np.asarray(empty, float)
    n = load.shape[0] - 1
    best, arg = np.inf, None
    for qi in itertools.permutations(range(n)):
        for qp in itertools.permutations(range(n)):
            c = empty[n, qi[0]] + load[n, n] + empty[qp[-1], n]
            c += sum(load[i, p] for i, p in zip(qi, qp))
            c += sum(empty[qp[k], qi[k + 1]] for k in range(n - 1))
            if c < best:
                best, arg = c, (qi, qp)
    return best, arg


def matrices_of(instance):
    """(load, empty) of a coordinate instance with types, computed here from the points and the metric."""
    I, P = instance.item_xy, instance.place_xy
    d = I[:, None, :] - P[None, :, :]
    if instance.metric == "euclidean":
        D = np.sqrt((d ** 2).sum(-1))
    elif instance.metric == "manhattan":
        D = np.abs(d).sum(-1)
    else:
        D = np.abs(d).max(-1)
    load = D.copy()
    if instance.item_types is not None:
        n = instance.n
        ti, tp = np.array(instance.item_types), np.array(instance.placeholder_types)
        load[:n, :n] = np.where(ti[:, None] == tp[None, :], D[:n, :n], np.inf)
    return load, D.T.copy()
