"""ament_python package tether_sim: `colcon build` on a ROS 2 install, `pip install -e .` in a venv.

Versions are pinned in requirements.txt only; here the dependencies are named.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "tether_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/msg_configs", glob("msg_configs/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/urdf", glob("urdf/*.urdf")),
        (f"share/{PACKAGE}/foxglove", glob("foxglove/*.json")),
        (f"share/{PACKAGE}/rviz", glob("rviz/*.rviz")),
    ],
    python_requires=">=3.10",
    install_requires=["numpy", "numba", "PyYAML", "pymsis", "mcap", "mcap-ros2-support", "matplotlib", "tqdm",
                      "foxglove-sdk", "websockets", "control", "slycot", "scipy", "highspy"],
    extras_require={"dask": ["dask[distributed]"]},
    zip_safe=True,
    maintainer="tether_sim developers",
    maintainer_email="tether-sim@example.com",
    description="Tethered-subsatellite libration under day/night atmospheric density: ROS 2 nodes and CLI",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "tether-sim = tether_sim.cli.main:main",
            "simulator = tether_sim.nodes.simulator:main",
            "density_model = tether_sim.nodes.density_model:main",
            "monitor = tether_sim.nodes.monitor:main",
            "bringup = tether_sim.nodes.bringup:main",
            "recorder = tether_sim.nodes.recorder:main",
            "replay = tether_sim.nodes.replay:main",
            "controller = tether_sim.nodes.controller:main",
            "scene = tether_sim.nodes.scene:main",
            "foxglove_bridge = tether_sim.nodes.foxglove_bridge:main",
        ],
    },
)
