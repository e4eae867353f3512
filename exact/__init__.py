"""The exact layer on OR-Tools and cvxpy (installed as :mod:`jra_jax.exact`).

The reconnection model shared by PPR sub-problems, Large-alpha and whole
instances lives here; see the README's architecture section.
"""
