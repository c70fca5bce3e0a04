import os
from glob import glob

from setuptools import find_packages, setup

package_name = "ahis_lqg"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*.yaml")),
        (os.path.join("share", package_name, "config", "models"), glob("config/models/*.yaml")),
        (os.path.join("share", package_name, "launch"), glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="AHIS rig software team",
    maintainer_email="rig-software@ahis.example.org",
    description="LQG compensator of the active HIS: design core (LQR, Kalman, reduction, presets, predictions) and the 1 kHz compensator node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "compensator = ahis_lqg.nodes.compensator:main",
        ],
    },
)
