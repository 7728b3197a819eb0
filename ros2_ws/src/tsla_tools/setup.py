"""ament_python package tsla_tools (built by colcon; see the workspace README)."""

from setuptools import find_packages, setup

package_name = "tsla_tools"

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
        "TS-LA tools: disturbance node, MCAP recorder and replay, trainer, experiments, and the tsla launcher CLI."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": ["disturbance = tsla_tools.nodes.disturbance_node:main", "recorder = tsla_tools.nodes.recorder_node:main", "replay = tsla_tools.nodes.replay_node:main", "view = tsla_tools.nodes.view_node:main", "foxglove = tsla_tools.nodes.foxglove_node:main", "tsla = tsla_tools.cli.main:main"]},
)
