"""WheelsetBogie's Python side as a package.

Today it holds the allowed-GPE study for any vehicle (:mod:`wheelsetbogie.study`,
``python -m wheelsetbogie.study --vehicle FILE.toml``) and what it needs: formula (17)
and the contact-force amplitude (:mod:`.formula17`), the vehicle file
(:mod:`.vehicle`), the FMU driven through fmpy (:mod:`.fmu`), parallel exact-solver runs
(:mod:`.parallel`), the tolerance Monte Carlo (:mod:`.tolerance`) and the report
(:mod:`.report`). The demo, the coupled-system master and the tests still live beside it
in ``python/`` and import from it.
"""

__version__ = "0.1.0"
