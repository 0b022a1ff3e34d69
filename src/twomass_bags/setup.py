"""twomass_bags: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_bags",
    version="0.2.0",
    description=("ROS-free rosbag2 I/O: reader, writers, codec, repair, info, export"),
    packages=find_packages(include=["twomass_bags", "twomass_bags.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed"]},
    install_requires=[
        "twomass_common",
        "numpy",
        "PyYAML",
        "scipy",
        "rosbags",
        "mcap",
        "zstandard",
        "lz4",
    ],
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_bags"]),
                ("share/twomass_bags", ["package.xml"])],
    zip_safe=False,
)
