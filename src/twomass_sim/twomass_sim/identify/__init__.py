"""Identification of the two-mass plant (eqs. 1-4) from a measured run.

``data`` reads and checks the record, ``firstguess`` solves the equations of the
plant with the measured signals for a first estimate, ``fit`` refines it by output
error through the project's plant kernel, ``freq`` gives frequency responses and
``report`` draws them. ``identify`` ties them together.
"""
