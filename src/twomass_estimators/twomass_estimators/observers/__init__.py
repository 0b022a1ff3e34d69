"""Model-based estimators on the linear two-mass model: Kalman filter and Luenberger observer."""
