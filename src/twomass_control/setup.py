"""colcon (ament_python) entry: metadata is in pyproject.toml; this adds the ament index."""

from setuptools import setup

setup(data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_control"]),
                  ("share/twomass_control", ["package.xml"])])
