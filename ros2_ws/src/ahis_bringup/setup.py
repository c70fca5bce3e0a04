import os
from glob import glob

from setuptools import find_packages, setup

package_name = "ahis_bringup"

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
    description="Bring-up of the rig graph: launch files, graph configurations, the ahis command-line tool and process supervision.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ahis = ahis_bringup.cli.main:main",
            "rig_loop = ahis_bringup.rig_loop:main",
        ],
    },
)
