"""An example estimator plug-in: a reduced-order observer, entry point ``reduced_observer``."""
