"""Interface hygiene (issue 16): a diverging simulation is a ``DivergenceError`` wherever it
happens, no package imports another package's private module, and the Ipopt helpers the
packages share are public (:mod:`tot_numeric.ipopt`)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import casadi as ca
import pytest

from tot_closedform import DivergenceError, InvalidParameterError, YawModel
from tot_control import CallablePlant, simulate
from tot_identify import ZigZag, synthesize_log

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("tot_closedform", "tot_numeric", "tot_vehicle", "tot_identify", "tot_control",
            "benchmarks")

#: r' = sqrt(0.3 - t): the state is not a number from t = 0.3 s on (a diverging plant, without
#: the integrator's long struggle of a finite-time blow-up)
BLOWUP = CallablePlant(lambda t, x, u: [x[1], ca.sqrt(0.3 - t) + 0.0 * u], u_min=-1.0,
                       u_max=1.0)


class _Zero:
    """A controller that commands 0."""

    def initial_state(self) -> tuple:
        return ()

    def update(self, state, psi, r, psi_d, r_d, rdot_d, dt):
        return 0.0, math.nan, state


@pytest.mark.parametrize("method", ["rk", "cvodes"])
def test_simulate_reports_divergence(method):
    with pytest.raises(DivergenceError, match="diverged"):
        simulate(BLOWUP, _Zero(), 0.0, 2.0, r0=1.0, method=method)


def test_synthetic_logs_report_divergence():
    """(through tot_control.PlantIntegrator, which raises it)"""
    with pytest.raises(DivergenceError, match=r"0\.3"):
        synthesize_log(BLOWUP, ZigZag(1.0, 0.3), 2.0, rate=20.0, r0=1.0)
    # DivergenceError is a FloatingPointError: callers that caught that still do
    assert issubclass(DivergenceError, FloatingPointError)


def _private_imports() -> set[tuple[str, str]]:
    """(file, module) for every import of another package's private module (``tot_x._y``)."""
    found = set()
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            tree = ast.parse(path.read_text(), str(path))
            for node in ast.walk(tree):
                names = []
                if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names = [node.module]
                elif isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                for mod in names:
                    parts = mod.split(".")
                    if parts[0] in PACKAGES and parts[0] != pkg and any(
                            p.startswith("_") for p in parts[1:]):
                        found.add((str(path.relative_to(ROOT)), mod))
    return found


#: Being rewritten on other branches (issue 16): the fits move to tot_numeric.ipopt, the
#: autopilot gets a public arc integral. Remove an entry when its branch lands.
PENDING = {
    ("tot_identify/fit.py", "tot_numeric._common"),
    ("tot_identify/vehicle_fit.py", "tot_numeric._common"),
    ("tot_control/autopilot.py", "tot_closedform._arcs"),
}


def test_no_package_imports_another_package_private_module():
    assert _private_imports() <= PENDING


def test_the_shared_ipopt_helpers_are_public():
    import tot_numeric._common as common
    import tot_numeric.ipopt as ipopt

    for name in ipopt.__all__:
        assert getattr(common, name) is getattr(ipopt, name)  # the old import still works
    assert ipopt.ipopt_converged("Solve_Succeeded")
    assert not ipopt.ipopt_converged("Maximum_Iterations_Exceeded")
    assert ipopt.validate_ipopt_options({"max_iter": 5}) == {"max_iter": 5}
    with pytest.raises(InvalidParameterError, match="nonexistent"):
        ipopt.validate_ipopt_options({"nonexistent": 1})
    merged = ipopt.merge_ipopt_options({"ipopt.tol": 1e-6})
    assert merged["tol"] == 1e-6 and merged["max_iter"] == ipopt.IPOPT_DEFAULTS["max_iter"]


def test_no_dead_rate_derivative():
    from tot_control import Plant

    assert not hasattr(Plant.exact(YawModel.paper()), "rate_derivative")
