"""twomass_bringup: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_bringup",
    version="0.2.0",
    description=("Graph files, the launcher that starts them, bag replay through estimator nodes"),
    packages=find_packages(include=["twomass_bringup", "twomass_bringup.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed", "graphs/*.yaml"]},
    install_requires=[
        "twomass_common",
        "twomass_bags",
        "twomass_plant",
        "twomass_control",
        "twomass_estimators",
        "twomass_sim",
        "twomass_nodes",
        "PyYAML",
        "setproctitle",
    ],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_bringup"]),
                ("share/twomass_bringup", ["package.xml"])],
    zip_safe=False,
)
