"""ament_python package mm_description; also installable with pip (`pip install src/mm_description[pip]`)."""

from glob import glob

from setuptools import find_namespace_packages, setup

package_name = "mm_description"

setup(
    name=package_name,
    version="0.1.0",
    description="Robot model of the Fareh et al. (2019) mobile manipulator: parameters, URDF, kinematics, dynamics.",
    license="Apache-2.0",
    python_requires=">=3.10",
    # Namespace discovery: the data folders (urdf/, config/, ...) are part of the package, not stray packages.
    packages=find_namespace_packages(include=[package_name, f"{package_name}.*"], exclude=["*.__pycache__"]),
    include_package_data=True,
    package_data={package_name: ["urdf/*.urdf", "config/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/urdf", glob("mm_description/urdf/*")),
        (f"share/{package_name}/config", glob("mm_description/config/*.xml")),
    ],
    # A ROS 2 install provides these through package.xml (rosdep); pip users get them here.
    install_requires=["setuptools"],
    # `colcon test` runs pytest only for packages that declare it as a test dependency.
    extras_require={"test": ["pytest"], "pip": ["numba", "numpy", "pin", "PyYAML", "sympy"]},
    zip_safe=False,
    entry_points={"console_scripts": []},
)
