"""Estimators of the load speed w2 and the shaft torque ms from w1 and me alone."""
