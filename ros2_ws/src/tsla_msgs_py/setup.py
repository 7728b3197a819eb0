"""ament_python package tsla_msgs_py (built by colcon; see the workspace README)."""

from setuptools import find_packages, setup

package_name = "tsla_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["data/*", "data/**/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="TS-LA team",
    maintainer_email="team@ts-la.dev",
    description=(
        "The TS-LA graph's interface: topic and joint names, QoS, message/array conversions, message definitions for bags."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
