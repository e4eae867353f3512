"""How jra-jax drives highspy: quiet single-threaded instances, and time limits per run."""

from __future__ import annotations

from .quiet import quiet_fds


def new_highs(threads: int = 1, **options):
    """A ``highspy.Highs()`` with its output off, ``threads`` threads and ``options`` (name=value) set."""
    import highspy

    with quiet_fds(1):  # the first Highs() of a process prints a banner
        h = highspy.Highs()
    for name, value in (("output_flag", False), ("threads", int(threads)), *options.items()):
        h.setOptionValue(name, value)
    return h


def run_for(h, seconds: float | None) -> None:
    """``h.run()`` for at most ``seconds`` more (None: no limit).

    HiGHS's ``time_limit`` counts every ``run()`` of one instance
    (``getRunTime``), not the current one: a warm LP re-solved with the
    time left as its limit stopped at once when its runs had added up to
    more than that (docs/history.md, "Trays: two seeds with SCIP's cuts in the race, a
    warm LP phase").
    """
    h.setOptionValue("time_limit", float("inf") if seconds is None else h.getRunTime() + float(seconds))
    h.run()
