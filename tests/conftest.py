"""Shared test helpers: the independent reference integrator (scipy DOP853)."""

from __future__ import annotations

import pytest

from tot_closedform import YawModel
from tot_closedform.verify import integrate_phases

__all__ = ["integrate_phases"]


@pytest.fixture(scope="session")
def paper_model() -> YawModel:
    return YawModel.paper()
