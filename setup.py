"""Build the compiled search kernel (``secmarl._kernel``); everything else is in pyproject.toml.

The extension is optional: without a C++ compiler the install still succeeds and the planner
uses its Python kernel (``secmarl._fast``), which gives the same plans, more slowly.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "secmarl._kernel",
            ["secmarl/_kernel.cpp"],
            language="c++",
            extra_compile_args=["-O3", "-std=c++17"],
            optional=True,
        )
    ]
)
