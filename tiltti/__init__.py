"""tiltti: tiltrotor whirl flutter by the transient perturbation method, for ensembles at once."""

__version__ = "0.1.0"
