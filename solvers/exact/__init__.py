"""The exact solvers over a candidate set: milp, pathbb, coverage and exactpolish (docs/solvers.md).

Importing the package loads nothing; the registry imports the solver modules.
"""
