from setuptools import find_packages, setup

package_name = "ahis_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["*.xml"]},   # Fast DDS profiles (ros.use_fast_heartbeats, ros.use_loopback_udp)
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="AHIS rig software team",
    maintainer_email="rig-software@ahis.example.org",
    description="Shared definitions of the active-HIS rig graph: topics, QoS, limits, units, parameter files.",
    license="Apache-2.0",
)
