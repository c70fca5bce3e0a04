import os
from glob import glob

from setuptools import find_packages, setup

package_name = "ahis_rig_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*")),
        (os.path.join("share", package_name, "launch"), glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="AHIS rig software team",
    maintainer_email="rig-software@ahis.example.org",
    description="Real-rig bridge: serial link to the rig microcontroller with the plant's topic contract.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "rig_bridge = ahis_rig_bridge.nodes.rig_bridge:main",
            "fake_device = ahis_rig_bridge.fake_device:main",
        ],
    },
)
