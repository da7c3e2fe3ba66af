"""The compiled geometry kernels (tamp/_geometry_kernels.c); everything else is in pyproject.toml.

Floating-point contraction is off so that the kernels round exactly as their Python versions do.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "tamp._geometry_kernels",
            ["tamp/_geometry_kernels.c"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,  # without a C compiler the package falls back to the Python kernels
        )
    ]
)
