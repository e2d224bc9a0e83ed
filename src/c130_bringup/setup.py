from glob import glob

from setuptools import find_packages, setup

package_name = "c130_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={f"{package_name}.analysis": ["data/*.json"]},  # the packaged limits
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/live", glob("live/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="C-130 FTC maintainers",
    maintainer_email="maintainers@c130-ftc.org",
    description="Bringup and trial tools for the C-130 FTC graph",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "recorder = c130_bringup.bags.recorder_node:main",
            "bringup = c130_bringup.graph.bringup:main",
            "campaign = c130_bringup.campaign.main:main",
            "replay = c130_bringup.cli.replay:main",
            "live = c130_bringup.live.node:main",
            "evaluate = c130_bringup.analysis.evaluate:main",
            "best_achievable = c130_bringup.analysis.best_achievable:main",
        ],
    },
)
