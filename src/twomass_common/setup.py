"""twomass_common: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_common",
    version="0.2.0",
    description=("Shared contract of the rig: errors, typed configs, scenarios, topic names"),
    packages=find_packages(include=["twomass_common", "twomass_common.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "*.xml", "py.typed"]},
    install_requires=[
        "numpy",
        "PyYAML",
    ],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_common"]),
                ("share/twomass_common", ["package.xml"])],
    zip_safe=False,
)
