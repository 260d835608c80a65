"""The `slow` marker: what `bash tests/run.sh --quick` leaves out. The full command (CI)
runs everything. Slow are whole modules that need what the quick loop does not build
(other platforms' binaries, Wine) or that run long co-simulations and Dask clusters;
single tests can carry `@pytest.mark.slow` themselves."""

from __future__ import annotations

import pytest

SLOW_MODULES = {
    "test_wine",  # win64 binaries under Wine: cross builds
    "test_binaries",  # every platform's binaries, statically
    "test_sweep",  # Dask LocalClusters, killed workers and clients
    "test_soak",  # long random closed loops
    "test_wire_hand",  # the PythonFMU hand at 0.5 ms, FMPy's and libcosim's masters
}


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: left out by the quick loop (tests/run.sh --quick)")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.module.__name__.rsplit(".", 1)[-1] in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
