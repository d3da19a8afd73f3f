"""ament_python package mm_sim; also installable with pip (`pip install src/mm_sim[pip]`)."""

from glob import glob

from setuptools import find_namespace_packages, setup

package_name = "mm_sim"

setup(
    name=package_name,
    version="0.1.0",
    description="PyBullet and exact-model plants with emulated hardware behind an rclpy bridge node.",
    license="Apache-2.0",
    python_requires=">=3.10",
    # Namespace discovery: the data folders (urdf/, config/, ...) are part of the package, not stray packages.
    packages=find_namespace_packages(include=[package_name, f"{package_name}.*"], exclude=["*.__pycache__"]),
    include_package_data=True,
    package_data={package_name: ["presets/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/presets", glob("mm_sim/presets/*")),
    ],
    # A ROS 2 install provides these through package.xml (rosdep); pip users get them here.
    install_requires=["setuptools"],
    # `colcon test` runs pytest only for packages that declare it as a test dependency.
    extras_require={"test": ["pytest"], "pip": ["numpy", "scipy", "pybullet", "PyYAML", "mm_description"]},
    zip_safe=False,
    entry_points={"console_scripts": ["bridge = mm_sim.nodes.bridge:main"]},
)
