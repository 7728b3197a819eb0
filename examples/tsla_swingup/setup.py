"""ament_python package tsla_swingup: the controller ``swingup`` for TS-LA.

The entry point of the group ``tsla.controllers`` is what makes ``swingup`` known to every
``tsla`` command (``tsla up``, ``tsla switch``, scenarios, sweeps, the report); the console
script runs it as a ROS node (``ros2 run tsla_swingup swingup``).
"""

from setuptools import find_packages, setup

package_name = "tsla_swingup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="TS-LA team",
    maintainer_email="team@ts-la.dev",
    description="Energy swing-up with an LQR catch: an example TS-LA controller plugin",
    license="Apache-2.0",
    entry_points={
        "tsla.controllers": ["swingup = tsla_swingup.law:RECORD"],
        "console_scripts": ["swingup = tsla_swingup.law:main"],
    },
)
