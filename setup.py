"""ament_python package eg_ros: one console script per node, installed into lib/eg_ros for `ros2
run`."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "eg_ros"
NODES = ["gridworld", "model", "empowerment", "explorer"]

setup(
    name=PACKAGE,
    version="0.2.0",
    packages=find_packages(include=["eg_ros", "eg_ros.*"]),
    package_data={"eg_ros.core": ["maps/*.txt"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/rviz", ["rviz/eg_ros.rviz"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="eg_ros maintainers",
    description="Exploration via empowerment gain as ROS 2 nodes over a grid world.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"{node} = eg_ros.nodes.{node}_node:console_script" for node in NODES
        ]
    },
)
