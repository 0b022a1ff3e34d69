"""twomass_estimators: pip and colcon (ament_python) both build from this file.

All metadata is here rather than in pyproject.toml: colcon-python-setup-py reads it from
``setup.py --dry-run`` and cannot parse what ``requires-python`` would put there.
"""

from setuptools import find_packages, setup

setup(
    name="twomass_estimators",
    version="0.2.0",
    description=("Neural, Kalman and Luenberger estimators of load speed and shaft torque"),
    packages=find_packages(include=["twomass_estimators", "twomass_estimators.*"]),
    package_data={"": ["*.json", "*.yaml", "*.c", "py.typed", "models/**/*.json"]},
    install_requires=[
        "twomass_common",
        "twomass_bags",
        "twomass_plant",
        "numpy",
        "scipy",
        "filterpy",
        "torch",
        "matplotlib",
        "tqdm",
    ],
    # The built-in estimators are found the way a plug-in is (registry.py).
    entry_points={"twomass.estimators": [
        "nn_ff = twomass_estimators.neural.register:nn_ff",
        "nn_cf = twomass_estimators.neural.register:nn_cf",
        "nn_ff_opt = twomass_estimators.neural.register:nn_ff_opt",
        "nn_ff_robust = twomass_estimators.neural.register:nn_ff_robust",
        "nn_cf_robust = twomass_estimators.neural.register:nn_cf_robust",
        "nn_plus = twomass_estimators.neural.register:nn_plus",
        "linear = twomass_estimators.neural.register:linear",
        "kalman = twomass_estimators.observers.register:KALMAN",
        "kalman_adaptive = twomass_estimators.observers.register:KALMAN_ADAPTIVE",
        "luenberger = twomass_estimators.observers.register:LUENBERGER",
    ]},
    data_files=[("share/ament_index/resource_index/packages", ["resource/twomass_estimators"]),
                ("share/twomass_estimators", ["package.xml"])],
    zip_safe=False,
)
