"""The ``jra`` command line (installed as :mod:`jra_jax.cli`)."""
