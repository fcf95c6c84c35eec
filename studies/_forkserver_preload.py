"""Imported once by the local executor's fork server: warms it (see :mod:`placement.studies.warm`).

A module rather than a function because ``multiprocessing`` preloads fork servers by module
name. Any failure is swallowed: workers then warm themselves on their first run, exactly as
without a preload (a fork server that died on an exception would break the whole pool).
"""

try:
    from placement.studies.warm import warm

    warm()
except Exception:  # noqa: BLE001, S110 - only an optimisation; the runs report real errors
    pass
