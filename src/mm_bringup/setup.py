"""ament_python package mm_bringup; also installable with pip (`pip install src/mm_bringup[pip]`)."""

from glob import glob

from setuptools import find_namespace_packages, setup

package_name = "mm_bringup"

setup(
    name=package_name,
    version="0.1.0",
    description="Process orchestration, MCAP recording, replay and analysis for the mm workspace.",
    license="Apache-2.0",
    python_requires=">=3.10",
    # Namespace discovery: the data folders (urdf/, config/, ...) are part of the package, not stray packages.
    packages=find_namespace_packages(include=[package_name, f"{package_name}.*"], exclude=["*.__pycache__"]),
    include_package_data=True,
    package_data={package_name: ["config/*", "config/studies/*", "config/calibration/*", "launch/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/config", glob("mm_bringup/config/*.*")),
        (f"share/{package_name}/config/studies", glob("mm_bringup/config/studies/*")),
        (f"share/{package_name}/config/calibration", glob("mm_bringup/config/calibration/*")),
        (f"share/{package_name}/launch", glob("mm_bringup/launch/*")),
    ],
    # A ROS 2 install provides these through package.xml (rosdep); pip users get them here.
    install_requires=["setuptools"],
    # `colcon test` runs pytest only for packages that declare it as a test dependency.
    extras_require={"test": ["pytest"], "pip": ["numpy", "PyYAML", "matplotlib", "mcap", "rosbags", "ray", "scipy",
                                                "pyarrow", "optuna", "cmaes", "foxglove-sdk", "mm_description",
                                                "mm_control", "mm_sim"]},
    zip_safe=False,
    entry_points={"console_scripts": ["mm = mm_bringup.cli:main", "recorder = mm_bringup.nodes.recorder:main",
                                        "replay = mm_bringup.nodes.replay:main",
                                        "container = mm_bringup.nodes.container:main",
                                        "foxglove_view = mm_bringup.nodes.foxglove_view:main"],
                  # the test kit's fixtures in every pytest run (docs/testing.md); `-p no:mm_bringup` turns it off
                  "pytest11": ["mm_bringup = mm_bringup.testing.plugin"]},
)
