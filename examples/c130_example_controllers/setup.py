from setuptools import find_packages, setup

package_name = "c130_example_controllers"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="C-130 FTC maintainers",
    maintainer_email="maintainers@c130-ftc.org",
    description="Example controller plugins for the C-130 fuel-system arena",
    license="Apache-2.0",
    entry_points={
        # The plugin group: each name becomes a controller usable everywhere a built-in is.
        "c130_ftc_controllers.controllers": [
            "mirror_pairs = c130_example_controllers.mirror_pairs:SPEC",
            "learned_policy = c130_example_controllers.learned_policy:SPEC",
        ],
        "console_scripts": [
            "train = c130_example_controllers.train:main",
        ],
    },
)
