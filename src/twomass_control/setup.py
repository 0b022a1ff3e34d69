"""twomass_control: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_control",
    version="0.2.0",
    description=("PI speed controller with shaft-torque and speed-difference feedbacks (eqs. 5-9)"),
    packages=find_packages(include=["twomass_control", "twomass_control.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed"]},
    install_requires=[
        "twomass_common",
        "twomass_plant",
        "numpy",
    ],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_control"]),
                ("share/twomass_control", ["package.xml"])],
    zip_safe=False,
)
