"""twomass_reduced_observer: an estimator plug-in, found through its entry point.

Install it next to twomass (``pip install examples/twomass_reduced_observer``) and the
name ``reduced_observer`` works wherever an estimator name is accepted.
"""

from setuptools import setup

setup(
    name="twomass_reduced_observer",
    version="0.1.0",
    description="Reduced-order (Gopinath) observer of load speed and shaft torque for twomass",
    packages=["twomass_reduced_observer"],
    package_data={"twomass_reduced_observer": ["py.typed"]},
    install_requires=["twomass_common", "twomass_plant", "twomass_estimators", "numpy"],
    # The group twomass's registry reads; the name is what --estimators/--feedback take.
    entry_points={"twomass.estimators": [
        "reduced_observer = twomass_reduced_observer.register:REDUCED_OBSERVER",
    ]},
    data_files=[("share/ament_index/resource_index/packages",
                 ["resource/twomass_reduced_observer"]),
                ("share/twomass_reduced_observer", ["package.xml"])],
    zip_safe=False,
)
