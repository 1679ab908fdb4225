"""Build the project's FMI 2.0 layer (``leafspring_fmu/fmu/native/fmi2_python.c``) with
the machine's C compiler at install time; everything else is in pyproject.toml.

It is a plain shared library, not a Python extension module: it links no libpython and
resolves the Python C-API at run time (see the file's header), so one binary serves
Python hosts and C hosts. ``leafspring build`` copies it into each FMU.
"""
from setuptools import Extension, setup

setup(ext_modules=[Extension(
    "leafspring_fmu.fmu.native.fmi2_python",
    sources=["leafspring_fmu/fmu/native/fmi2_python.c"],
    libraries=["dl", "pthread"],
    define_macros=[("_GNU_SOURCE", None)],
    extra_compile_args=["-std=c99", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra"],
    # never unloaded: the interpreter it may start and the C-API it resolved outlive dlclose
    extra_link_args=["-Wl,-z,nodelete"],
)])
