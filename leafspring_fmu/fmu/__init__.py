"""The spring as an FMI 2.0 co-simulation FMU (docs/fmu.md).

- ``variables``: the FMU's variables and units (docs/specification.md §6), one table for both sides;
- ``slave``: the pythonfmu facade that runs inside the FMU (no physics);
- ``bundle``: which package modules and requirements the FMU carries;
- ``model_description``: completion of pythonfmu's modelDescription.xml;
- ``build``: ``build_fmu`` (packaging, completion, validation);
- ``command``: the ``leafspring build`` subcommand;
- ``native/fmi2_python.c``: the FMU's binary, the project's FMI 2.0 layer (compiled at
  install by ``setup.py``); ``native_binary``: puts it and ``python.cfg`` into an FMU;
- ``host_env``: the ``leafspring host-env`` subcommand (what a non-Python host needs).

Importing this package imports none of them: the slave must not pull in the build.
"""
