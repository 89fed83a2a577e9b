"""The minimum-time turn of the coupled surge-sway-yaw vehicle (``docs/vehicle.md``).

Problem: from straight running at ``U0`` (or any given state) reach the heading ``psi3`` with
``r = 0`` (``terminal="heading"``) and also ``v = 0`` (``terminal="straight"``; with a rudder
state also ``delta = 0``, so that the vehicle then runs straight), in minimum time, with
``|delta| <= delta_max`` and, when set, the rudder rate limit ``|delta'| <= delta_rate_max``
and the fin lag ``delta' = (c - delta)/T_delta`` (command ``|c| <= delta_max``).

The structure of the optimum is **not assumed** (it is not the paper's one-switch profile):

1. *Discovery*: single-phase direct collocation (Radau IIA, degree 3, ``intervals`` uniform
   intervals, free final time; controls piecewise constant: the rudder, the rudder rate or the
   command; ``|.|`` smoothed as ``sqrt(z^2 + eps^2)``). The control of each interval is
   classified as on a bound (``"bang+"``, ``"ramp-"``, ``"hold+"``, ``"lag-"``, ...) or
   interior (an interval holding a switch); that gives the phase sequence and guessed
   durations.
2. *Refinement*: multiple shooting on the phase durations with the control fixed on each phase
   (CVODES, tolerances 1e-12, with its sensitivities), minimising their sum with Ipopt subject
   to the terminal conditions and the actuator's junction conditions. Phases that collapse to
   zero are dropped and the problem re-solved. The arrival time is then exact to the
   integrator's tolerance, not to a mesh.
3. *Verification*: an independent re-integration (:func:`tot_vehicle.simulate`) of the
   refined rudder schedule gives :attr:`~ManoeuvreResult.defect`, relative to the turn's own
   scale; Pontryagin's conditions are checked on the refined solution (costates from the
   variational equations, multipliers from the switching conditions; the switching function
   must change sign at each switch and nowhere else, ``H = 0`` along the trajectory); and the
   refined ``T*`` must not exceed the collocation's ``T``.

Phase kinds: ``bang+/-`` rudder at ``+-delta_max`` (no rudder state); ``ramp+/-`` rudder rate
at ``+-delta_rate_max``; ``hold+/-`` rudder held at ``+-delta_max`` by a rate-limited actuator;
``lag+/-`` fin lag towards the command ``+-delta_max`` (with a rate limit as well, only while
the lag rate stays within it).

NLPs are built once per actuator kind, terminal condition and structure (module cache) with
the vehicle's coefficients, the initial state, the target and the actuator numbers as NLP
parameters: a new ``psi3``, initial state or vehicle re-solves without rebuilding. Pass the
previous result as ``guess`` to skip the discovery (warm re-solve); if the warm solution fails
verification the full discovery runs.
"""


from .dynamics import clear_coupled_cache
from .request import T_DELTA_MIN
from .result import CoupledTurnResult, TurnPhase
from .solve import solve_min_time_turn

__all__ = ["T_DELTA_MIN", "CoupledTurnResult", "TurnPhase", "clear_coupled_cache",
           "solve_min_time_turn"]
