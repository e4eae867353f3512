"""jra-jax: a solver for the Joint Routing-Assignment problem."""
from .errors import InputError, JRAError, SolverError, TourError
from .instance import Instance, generate
from .tour import Tour, validate
from .warm import warm_up

__all__ = ["Instance", "Tour", "generate", "validate", "warm_up", "JRAError", "InputError", "TourError",
           "SolverError"]
__version__ = "0.1.0"
