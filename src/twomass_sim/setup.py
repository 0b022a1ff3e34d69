"""twomass_sim: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_sim",
    version="0.2.0",
    description=("The ROS-free closed loop: simulate into a bag, remake the shipped models"),
    packages=find_packages(include=["twomass_sim", "twomass_sim.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed"]},
    install_requires=[
        "twomass_common",
        "twomass_bags",
        "twomass_plant",
        "twomass_control",
        "twomass_estimators",
        "numpy",
        "matplotlib",
        "scipy",
        "tqdm",
        "dask",
        "distributed",
    ],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_sim"]),
                ("share/twomass_sim", ["package.xml"])],
    zip_safe=False,
)
