"""Evaluation of estimators over recorded runs (eq. 12), plots, and the structure study."""
