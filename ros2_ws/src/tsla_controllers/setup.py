"""ament_python package tsla_controllers (built by colcon; see the workspace README)."""

from setuptools import find_packages, setup

package_name = "tsla_controllers"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["data/*", "data/**/*", "anfis/_cepoch.so"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="TS-LA team",
    maintainer_email="team@ts-la.dev",
    description=(
        "LQR, ANFIS, PI and PID controller nodes and the bumpless controller mux."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = tsla_controllers.nodes.controller_node:main",
            "lqr = tsla_controllers.nodes.controller_node:lqr_main",
            "pi = tsla_controllers.nodes.controller_node:pi_main",
            "pid = tsla_controllers.nodes.controller_node:pid_main",
            "anfis = tsla_controllers.nodes.controller_node:anfis_main",
            "mpc = tsla_controllers.nodes.mpc_node:mpc_main",
            "nmpc = tsla_controllers.nodes.nmpc_node:nmpc_main",
            "mux = tsla_controllers.nodes.mux_node:main",
        ],
        # the built-in controllers register like any plugin (tsla_controllers.registry)
        "tsla.controllers": [
            "pi = tsla_controllers.node_specs:PI",
            "pid = tsla_controllers.node_specs:PID",
            "lqr = tsla_controllers.node_specs:LQR",
            "anfis = tsla_controllers.node_specs:ANFIS",
            "mpc = tsla_controllers.node_specs:MPC",
            "nmpc = tsla_controllers.node_specs:NMPC",
        ],
    },
)
