"""The two-mass drive: eqs. 1-4 of the paper with friction, backlash, torque loop and encoders."""

from twomass_plant.params import PRESETS, PlantParams, preset
from twomass_plant.plant import Measurement, Plant

__all__ = ["PRESETS", "Measurement", "Plant", "PlantParams", "preset"]
