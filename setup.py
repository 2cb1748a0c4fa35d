"""polamp: POLAMP (Policy Optimization to Learn Adaptive Motion Primitives) as a Python package.

It implements B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023. Lint configuration: ruff.toml (this file stays the only build file).
"""

from pathlib import Path

from setuptools import find_packages, setup

ROOT = Path(__file__).parent

setup(
    name="polamp",
    version="0.1.0",
    description=("POLAMP (Angulo, Panov, Yakovlev, IEEE RA-L 2023: Policy Optimization to Learn Adaptive Motion "
                 "Primitives in Path Planning With Dynamic Obstacles): learned PPO steering plugged into RRT and A* "
                 "for kinodynamic planning among moving cars"),
    long_description=(ROOT / "README.md").read_text() if (ROOT / "README.md").exists() else "",
    long_description_content_type="text/markdown",
    license="MIT",
    python_requires=">=3.10",
    packages=find_packages(include=["polamp", "polamp.*", "polamp_env", "polamp_env.*", "planners", "planners.*",
                                    "agents", "agents.*", "scenarios", "scenarios.*"]),
    include_package_data=True,
    package_data={"polamp_env": ["data/*.npz"],
                  "scenarios": ["data/*.json", "data/*.json.gz", "data/**/*.json", "data/**/*.json.gz"],
                  "agents": ["checkpoints/*.zip", "checkpoints/*.json", "checkpoints/*.md"]},
    # resume points (campaign/, *-latest) stay in the repository for the next training run, out of the wheel
    exclude_package_data={"agents": ["checkpoints/campaign/*", "checkpoints/*-latest.*"]},
    install_requires=[
        "numpy>=1.24",
        "gymnasium>=1.0,<2",
        "highway-env>=1.10",
        "pymunk>=7.0,<8",
        "pygame-ce>=2.4",
        "numba>=0.59",
        "shapely>=2.1",  # constrained_delaunay_triangles and orient_polygons split polygon obstacles
        "imageio>=2.31",
        "imageio-ffmpeg>=0.4.9",
        "matplotlib>=3.7",
        "tqdm>=4.60",
        "stable-baselines3>=2.3",
        "torch>=2.1",
        "tensorboard>=2.14",
    ],
    extras_require={
        # ruff: `ruff check .` runs before the tests (README, .ci/run); one minor series, so that a new
        # release's rules do not change the findings under CI
        "test": ["pytest>=7", "hypothesis>=6", "nbclient>=0.9", "nbformat>=5.9", "ipykernel>=6.20", "ruff>=0.17,<0.18"],
        "notebooks": ["jupyter>=1.0", "ipykernel>=6.20"],
        # --backend ray of the sweeps and of polamp train --seeds: Ray core is all they use (tasks, ray.wait);
        # ray[tune] would add pyarrow and tensorboardX for nothing. Below 3: a major release may change that API
        "ray": ["ray>=2.9,<3"],
        # the SST* and RRTX-Dubins baselines: 1.7.0 is the wheel whose bindings have control.SST (2.0.x
        # binds SST without a constructor) and geometric.RRTXstatic (absent from 2.0.x); Linux wheels only
        "ompl": ["ompl==1.7.0"],
    },
    entry_points={"console_scripts": ["polamp = polamp.cli:main"]},
    classifiers=["Programming Language :: Python :: 3", "Topic :: Scientific/Engineering :: Artificial Intelligence"],
)
