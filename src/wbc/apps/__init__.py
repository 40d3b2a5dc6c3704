"""The applications built on the :mod:`wbc` library: scenarios, the simulation runner, bench, sweep, video, viewer, CLI.

The library (everything in :mod:`wbc` outside this package) never imports
from here; these modules use the library only through its public API.
"""
