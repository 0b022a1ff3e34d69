"""twomass_nodes: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

import glob
import importlib.util
from pathlib import Path

from setuptools import Extension, find_packages, setup


def _dataplane() -> list[Extension]:
    """The compiled sample path (twomass_nodes.dataplane), built against the headers and
    libraries the ROS wheels put beside rclpy. Optional: where they are missing, the
    package installs without it and the nodes use rclpy alone.

    Found from rclpy's own location, not sys.prefix: colcon's build overrides that.
    """
    spec = importlib.util.find_spec("rclpy")
    if spec is None or spec.origin is None:
        return []
    site = Path(spec.origin).parents[1]  # .../lib/pythonX.Y/site-packages
    root = site.parents[2]
    libs = [str(root / "lib"), *sorted(glob.glob(str(site / "ros_*.libs")))]
    return [Extension(
        "twomass_nodes._dataplane", sources=["twomass_nodes/csrc/dataplane.c"],
        include_dirs=sorted(glob.glob(str(root / "include" / "*"))),
        library_dirs=libs, runtime_library_dirs=libs,
        libraries=["rcl", "rmw", "rcutils", "rosidl_runtime_c",
                   "sensor_msgs__rosidl_typesupport_c", "sensor_msgs__rosidl_generator_c"],
        extra_compile_args=["-O2"], extra_link_args=["-Wl,--disable-new-dtags"],
        optional=True)]


setup(
    name="twomass_nodes",
    version="0.2.0",
    description=("rclpy nodes: plant, reference, controller, estimator, recorder, player"),
    packages=find_packages(include=["twomass_nodes", "twomass_nodes.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed"]},
    ext_modules=_dataplane(),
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
