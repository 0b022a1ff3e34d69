"""twomass_cli: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_cli",
    version="0.2.0",
    description=("The twomass command line"),
    packages=find_packages(include=["twomass_cli", "twomass_cli.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed"]},
    install_requires=[
        "twomass_common",
        "twomass_bags",
        "twomass_plant",
        "twomass_control",
        "twomass_estimators",
        "twomass_sim",
        "twomass_nodes",
        "twomass_bringup",
        "numpy",
        "PyYAML",
        "torch",
    ],
    entry_points={"console_scripts": [
        "twomass = twomass_cli.main:main",
    ]},
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_cli"]),
                ("share/twomass_cli", ["package.xml"])],
    zip_safe=False,
)
