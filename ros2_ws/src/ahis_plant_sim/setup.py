import os
from glob import glob

from setuptools import find_packages, setup

package_name = "ahis_plant_sim"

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
    description="The emulated active-HIS half-car rig: physical and identified models, actuator, disturbance and sensor chains (core), and the plant, sensor, roll-actuator and rig-bridge nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "plant = ahis_plant_sim.nodes.plant:main",
            "lvdt_sensor = ahis_plant_sim.nodes.lvdt_sensor:main",
            "pressure_sensor = ahis_plant_sim.nodes.pressure_sensor:main",
            "roll_actuator = ahis_plant_sim.nodes.roll_actuator:main",
        ],
    },
)
