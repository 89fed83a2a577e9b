"""The minimum-time turn of the coupled surge-sway-yaw vehicle (``docs/vehicle.md``).

Problem: from straight running at ``U0`` (or any given state) reach the heading ``psi3`` with
``r = 0`` (``terminal="heading"``) and also ``v = 0`` (``terminal="straight"``; with a rudder
state also ``delta = 0``, so that the vehicle then runs straight), in minimum time, under the
vehicle's whole actuator: the rudder within its travel (``+-delta_max``, or the command limits
mapped through the actuator's sign), its rate limit ``|delta'| <= delta_rate_max``, its fin lag
``delta' = (c - delta)/T_delta`` and its dead time (the vehicle drifts under its held rudder
first).

The structure of the optimum is **not assumed** (it is not the paper's one-switch profile).
The stages, one module each, each importing only those before it:

- :mod:`.request`: the arguments checked (:func:`~.request.validate`) and whether ``r = 0`` is
  reachable at all (from the vehicle's eigenvalues, before any NLP);
- :mod:`.dynamics`: the integrators and CasADi functions, built once (:data:`CACHE`);
- :mod:`.discovery`: single-phase direct collocation (Radau IIA, degree 3, ``intervals``
  uniform intervals, free final time, controls piecewise constant, ``|.|`` smoothed);
- :mod:`.classify`: each interval's control labelled by the bound it is on (``"bang+"``,
  ``"ramp-"``, ``"lag-"``, ...) or interior (an interval holding a switch): the phase sequence
  and guessed durations;
- :mod:`.candidates`: the structures to refine (without inserted pulses, with the ramps of a
  fast rudder completed, ...);
- :mod:`.refine`: shooting on the phase durations with each phase's control fixed (CVODES at
  1e-12): Newton (Levenberg-Marquardt where it fails) for square structures, Ipopt otherwise;
  phases that collapse to zero are dropped;
- :mod:`.pmp`: Pontryagin's conditions on the refined bang-bang solution;
- :mod:`.verify`: the independent re-integration (:func:`tot_vehicle.simulate`, the commands
  through the whole actuator) and its defect at the turn's own scale, Pontryagin, the
  collocation bound; the candidate loop that keeps the verified one;
- :mod:`.sampled`: the turn on a zero-order-hold grid (``sample_time``);
- :mod:`.result`: :class:`CoupledTurnResult` (a yaw reference: ``at(t)``; the vehicle's state:
  ``state_at(t)``) and its :class:`TurnPhase`;
- :mod:`.solve`: :func:`solve_min_time_turn`, the driver (retries on a finer mesh, the warm
  re-solve, the time budget).

Phase kinds (``docs/api.md``): ``bang+/-`` rudder at a bound (set at once, or held there behind
a rate limit); ``ramp+/-`` rudder rate at ``+-delta_rate_max``; ``lag+/-`` fin lag towards a
bound; ``hold`` a rudder held inside its bounds (the drift of a dead time, a sampled command).

NLPs are built once per actuator kind, terminal condition and structure with the vehicle's
coefficients, the initial state, the target and the actuator numbers as NLP parameters: a new
``psi3``, initial state or vehicle re-solves without rebuilding. Pass the previous result as
``guess`` to skip the discovery (warm re-solve); if the warm solution fails verification the
full discovery runs.
"""


from . import dynamics
from .dynamics import CACHE, clear_coupled_cache
from .request import T_DELTA_MIN
from .result import CoupledTurnResult, TurnPhase
from .solve import solve_min_time_turn

__all__ = ["CACHE", "T_DELTA_MIN", "CoupledTurnResult", "TurnPhase", "clear_coupled_cache",
           "dynamics", "solve_min_time_turn"]
