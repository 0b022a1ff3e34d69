"""Shared contract of the twomass rig: errors, typed configs, scenarios, topics and bags."""
