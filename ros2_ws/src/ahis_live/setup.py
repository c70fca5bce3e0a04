import os
from glob import glob

from setuptools import find_packages, setup

package_name = "ahis_live"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["web/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="AHIS rig software team",
    maintainer_email="rig-software@ahis.example.org",
    description="Live view of the rig: Foxglove WebSocket server and a browser scope (read-only).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "live_view = ahis_live.nodes.live_view:main",
        ],
    },
)
