"""Build script for coop_kinematics (ament_python: colcon runs it; pip builds a wheel from it).

The version comes from package.xml, the one place it is written. Every YAML file under
config/ is installed under share/coop_kinematics/config/ with its sub-folders, so robot
files added later are shipped without editing this file.
"""

from pathlib import Path
from xml.etree import ElementTree

from setuptools import find_packages, setup

PACKAGE_NAME = "coop_kinematics"
SOURCE_DIR = Path(__file__).resolve().parent


def version_from_package_xml() -> str:
    """Return the <version> text of package.xml next to this file."""
    version = ElementTree.parse(SOURCE_DIR / "package.xml").getroot().findtext("version")
    if not version:
        raise SystemExit("package.xml: missing <version>")
    return version.strip()


def config_data_files() -> list[tuple[str, list[str]]]:
    """Return (install directory, [source files]) for every config/**/*.yaml.

    Source paths are relative to this file's directory (setuptools requires relative
    data_files paths); the install directory mirrors the file's folder under
    share/coop_kinematics/.
    """
    by_directory: dict[str, list[str]] = {}
    for path in sorted((SOURCE_DIR / "config").glob("**/*.yaml")):
        relative = path.relative_to(SOURCE_DIR)
        install_dir = (Path("share") / PACKAGE_NAME / relative.parent).as_posix()
        by_directory.setdefault(install_dir, []).append(relative.as_posix())
    return sorted(by_directory.items())


setup(
    name=PACKAGE_NAME,
    version=version_from_package_xml(),
    description=(
        "Product-of-exponentials kinematics of serial robots and of two cooperating "
        "robots, with ROS 2 Jazzy nodes"
    ),
    license="Apache-2.0",
    maintainer="coop-kinematics maintainers",
    maintainer_email="maintainers@coop-kinematics.dev",
    python_requires=">=3.11",
    packages=find_packages(include=[PACKAGE_NAME, f"{PACKAGE_NAME}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE_NAME}"]),
        (f"share/{PACKAGE_NAME}", ["package.xml"]),
        *config_data_files(),
    ],
    # Compatible ranges of every run-time dependency; the exact versions tested are pinned in
    # requirements/ (each pin inside its range: test/test_packaging.py). Lower bounds are the
    # pinned versions, except numpy, which may be a sourced ROS 2 Jazzy's (Ubuntu 24.04:
    # 1.26). analyze_bag checks the installed versions against these ranges at start
    # (coop_kinematics/analysis/dependencies.py). ROS itself (rclpy, message packages) comes
    # from a sourced ROS 2 Jazzy install or the "ros" extra (PyPI wheels), so a system
    # install's rclpy is never shadowed.
    install_requires=[
        "numpy>=1.26,<3",
        "sympy>=1.14,<2",
        "PyYAML>=6.0.2,<7",
        # rosbags: sqlite3 and ROS 1 bags, the type store (0.10 lacks what is used; 0.x
        # minor releases change the API)
        "rosbags>=0.11.9,<0.12",
        # mcap: MCAP read and written; zstandard and lz4: the codecs of MCAP chunks
        "mcap>=1.6,<2",
        "zstandard>=0.26,<1",
        "lz4>=4.4,<5",
        "matplotlib>=3.11,<4",
        "tqdm>=4.70,<5",
        # the servo's constrained solve (coop_kinematics/servo/constrained.py)
        "daqp>=0.11,<0.12",
        # collision model and distance queries (issue 20): coal for distances, trimesh
        # (scipy for its convex hulls, pycollada for DAE) for meshes
        "coal>=3.0.3,<4",
        "trimesh>=5.2,<6",
        "scipy>=1.17,<2",
        "pycollada>=0.9,<0.10",
        # pyarrow: relative.parquet and inputs.parquet (the format is stable across majors,
        # the writer API used is documented since 14)
        "pyarrow>=26.0.1,<27",
    ],
    extras_require={
        # compiled fast path for the generated evaluators (optional: plain numpy without it)
        "fast": ["numba>=0.68.1,<0.69", "llvmlite>=0.50,<0.51"],
        # analyze_bag --scheduler: the fleet's tasks on a Dask distributed cluster
        "fleet": ["dask[distributed]>=2026.8.0,<2027"],
        "ros": [
            "ros-jazzy-rclpy[fastrtps]",
            "ros-jazzy-common-interfaces",
            "ros-jazzy-ament-index-python",
        ],
    },
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "robot_kinematics = coop_kinematics.ros.robot_node:main",
            "cooperation = coop_kinematics.ros.cooperation_node:main",
            "joint_state_sim = coop_kinematics.ros.sim_node:main",
            "cooperative_servo = coop_kinematics.ros.servo_node:main",
            "coop_demo = coop_kinematics.ros.demo:main",
            "coop_servo_demo = coop_kinematics.ros.servo_demo:main",
            "derive = coop_kinematics.cli.derive:main",
            "analyze_bag = coop_kinematics.cli.analyze_bag:main",
        ],
    },
)
