"""twomass_testing: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_testing",
    version="0.2.0",
    description=("pytest fixtures for tests over a running graph: domains, processes, "
                 "streams"),
    packages=find_packages(include=["twomass_testing", "twomass_testing.*"]),
    package_data={"": ["py.typed"]},
    install_requires=[
        "twomass_bags",
        "twomass_common",
        "twomass_nodes",
        "numpy",
        "pytest",
    ],
    # pytest loads the fixtures of an installed plug-in by itself.
    entry_points={"pytest11": ["twomass = twomass_testing.plugin"]},
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_testing"]),
                ("share/twomass_testing", ["package.xml"])],
    zip_safe=False,
)
