"""WheelsetBogie's Python side as one package.

The commands, each run as ``python -m wheelsetbogie.<name>``: :mod:`.demo` (the main
job's simulation and report), :mod:`.coupled` (the scripted fmpy master of the coupled
system), :mod:`.bench` (scipy and fmpy beside the C ABI figures) and :mod:`.study` (the
allowed-GPE study of any vehicle). What they and the tests share, each in one place:
:mod:`.paths` (where the FMUs are), :mod:`.fmu` (the FMUs through fmpy),
:mod:`.formula17` (the calculated parameters, formula (17) and the force amplitude),
:mod:`.monolithic` (the coupled reference), :mod:`.masters` (libcosim and ecos); the
study's own parts are :mod:`.vehicle`, :mod:`.parallel`, :mod:`.tolerance` and
:mod:`.report`.
"""

__version__ = "0.1.0"
