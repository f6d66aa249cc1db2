"""Porohyperelastic (biphasic u-p) bodies: laws, the finite-strain formulation, time stepping."""
