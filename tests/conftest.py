"""Shared test helpers: the independent reference integrator (scipy DOP853), and the
hypothesis profiles.

Property tests explore new random examples on a developer's machine (profile ``dev``); under
CI (``CI`` set in the environment, as ``.ci/run`` is run) they are derandomized (profile
``ci``: the same examples every run, no example database), so that a CI verdict depends on the
code, not on the draw. A failure found by ``dev`` is a bug: fix it and pin the example with
``@example``.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from tot_closedform import YawModel
from tot_closedform.verify import integrate_phases

__all__ = ["integrate_phases"]

settings.register_profile("dev", print_blob=True)
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.load_profile(os.environ.get("TOT_HYPOTHESIS_PROFILE",
                                     "ci" if os.environ.get("CI") else "dev"))


@pytest.fixture(scope="session")
def paper_model() -> YawModel:
    return YawModel.paper()


@pytest.fixture
def saved_figures(monkeypatch):
    """The matplotlib figures ``benchmarks.plots.save_figure`` saves during the test, in order
    (each still written to its file)."""
    import benchmarks.plots as plots

    figs = []
    real = plots.save_figure

    def keep(fig, path):
        figs.append(fig)
        return real(fig, path)

    monkeypatch.setattr(plots, "save_figure", keep)
    return figs
