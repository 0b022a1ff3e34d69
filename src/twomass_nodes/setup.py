"""twomass_nodes: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_nodes",
    version="0.2.0",
    description=("rclpy nodes: plant, reference, controller, estimator, recorder, player"),
    packages=find_packages(include=["twomass_nodes", "twomass_nodes.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed"]},
    install_requires=[
        "twomass_common",
        "twomass_bags",
        "twomass_plant",
        "twomass_control",
        "twomass_estimators",
        "numpy",
        "PyYAML",
        "rosbags",
        "foxglove-sdk",
    ],
    entry_points={"console_scripts": [
        "twomass-plant = twomass_nodes.plant:main",
        "twomass-reference = twomass_nodes.reference:main",
        "twomass-controller = twomass_nodes.controller:main",
        "twomass-estimator = twomass_nodes.estimator:main",
        "twomass-recorder = twomass_nodes.recorder:main",
        "twomass-nodes = twomass_nodes.host:main",
        "twomass-viewer = twomass_nodes.viewer:main",
    ]},
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_nodes"]),
                ("share/twomass_nodes", ["package.xml"])],
    zip_safe=False,
)
