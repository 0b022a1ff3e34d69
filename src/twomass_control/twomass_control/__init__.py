"""PI speed control with shaft-torque and speed-difference feedbacks (eqs. 5-9)."""

from twomass_control.controller import ControllerParams, Gains, SpeedController, gains

__all__ = ["ControllerParams", "Gains", "SpeedController", "gains"]
