"""The twomass CLI, the offline simulator, the launcher and the bag tools."""
