"""ament_python package mm_bringup; also installable with pip (`pip install src/mm_bringup[pip]`)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "mm_bringup"

setup(
    name=package_name,
    version="0.1.0",
    description="Process orchestration, MCAP recording, replay and analysis for the mm workspace.",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(exclude=["test"]),
    include_package_data=True,
    package_data={package_name: ["config/*", "config/studies/*", "launch/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/config", glob("mm_bringup/config/*.*")),
        (f"share/{package_name}/config/studies", glob("mm_bringup/config/studies/*")),
        (f"share/{package_name}/launch", glob("mm_bringup/launch/*")),
    ],
    # A ROS 2 install provides these through package.xml (rosdep); pip users get them here.
    install_requires=["setuptools"],
    extras_require={"pip": ["numpy", "PyYAML", "matplotlib", "mcap", "rosbags", "ray", "scipy", "pyarrow", "optuna", "foxglove-sdk", "mm_description", "mm_control", "mm_sim"]},
    zip_safe=False,
    entry_points={"console_scripts": ["mm = mm_bringup.cli:main", "recorder = mm_bringup.nodes.recorder:main", "replay = mm_bringup.nodes.replay:main",
                                        "container = mm_bringup.nodes.container:main",
                                        "foxglove_view = mm_bringup.nodes.foxglove_view:main"]},
)
