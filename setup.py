"""Build the compiled search kernel (``secmarl.plan._kernel``); the rest is in pyproject.toml.

The extension is optional: without a C++ compiler the install still succeeds and the planner
uses its Python kernel (``secmarl.plan.kernel_python``), which gives the same plans, more slowly.
"""

import glob

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "secmarl.plan._kernel",
            ["secmarl/plan/_kernel.cpp"],
            depends=sorted(glob.glob("secmarl/plan/kernel/*.hpp")),
            language="c++",
            extra_compile_args=["-O3", "-std=c++17"],
            optional=True,
        )
    ]
)
