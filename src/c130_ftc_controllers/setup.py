from glob import glob

from setuptools import find_packages, setup

package_name = "c130_ftc_controllers"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["data/*.npz"]},  # neural_rl's trained weights
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="C-130 FTC maintainers",
    maintainer_email="maintainers@c130-ftc.org",
    description="Fault-tolerant controllers for the C-130 fuel system",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "estimator = c130_ftc_controllers.estimator_node:main",
            "diagnoser = c130_ftc_controllers.diagnoser_node:main",
            "prognoser = c130_ftc_controllers.prognoser_node:main",
            "train_neural_rl = c130_ftc_controllers.train_neural_rl:main",
            "neural_rl = c130_ftc_controllers.controller_node:main_neural_rl",
            "controller = c130_ftc_controllers.controller_node:main",
            "mpc = c130_ftc_controllers.controller_node:main_mpc",
            "offline_rl = c130_ftc_controllers.controller_node:main_offline_rl",
            "online_rl = c130_ftc_controllers.controller_node:main_online_rl",
            "none = c130_ftc_controllers.controller_node:main_none",
            "all_open = c130_ftc_controllers.controller_node:main_all_open",
            "random = c130_ftc_controllers.controller_node:main_random",
        ],
    },
)
