"""Trim, linearization and loop-at-a-time stability margins of the closed loop at hover.

Workflow (every step returns plain numbers in dataclasses; :meth:`HoverAnalysis.to_dict`
gives a JSON-ready dictionary)::

    cl = hover_closed_loop(position, yaw, climb_rate, params, plant)   # plant + ctrl + ref
    trim = trim_hover(cl)                       # ct.find_operating_point, residual < 1e-9
    lin = linearize_closed_loop(cl, trim)       # ct.linearize(copy_names=True), 13 states
    poles = pole_table(lin.A, trim)             # value, damping, w_n, dynamics it belongs to
    model = loop_model(cl, trim)                # plant P (12 minimal states) and gain K
    m = loop_margins(input_loop(model, "T"))    # GM/PM (all crossings), disk, delay, |S|, |T|
    res = analyze_hover(...)                    # all of the above, continuous and 100 Hz
    res.verdict                                 # margins against the floors (pass/fail)

Conventions
-----------
*Operating point.* Hover at ``position`` with reference yaw ``yaw`` and, optionally, a
constant climb rate. With a climb rate the reference moves (p_d = position + c t e3); the
tracking-error dynamics are still time invariant, so the trim is an equilibrium *in error
coordinates*: states with ``x' = (0, 0, c, 0, ...)`` (the position moves with the
reference, everything else is constant), found at t = 0 with the ``derivs`` argument of
``ct.find_operating_point``, and the linearization is taken at t = 0. The law has no
integral action: if the plant's mass differs from the controller's, the trim has a steady
altitude offset ``sigma_p(k_p dz) = g (1 - m_plant / m_ctrl)``, which exists only for
``|m_plant / m_ctrl - 1| < M_p / g`` (about 10 % with the paper's M_p = 1); outside that band
there is no hover equilibrium at all and :func:`trim_hover` raises :class:`TrimError`.

*States.* The plant carries the attitude as a 4-parameter quaternion, so its linearization
has 13 states. The analysis changes coordinates to ``(p, v, theta, w, n)`` with
``q = (1 + n) q0 ⊗ exp(theta / 2)``: ``theta`` is the small body-frame rotation vector and
``n`` the change of the quaternion's norm. ``n`` obeys ``n' = -2 k_norm n`` exactly and feeds
nothing (the plant outputs and the rotation use ``q / |q|``), so one closed-loop pole sits at
``-2 k_norm``: an artifact of the plant's norm stabiliser, unobservable from the rotation and
from every output. The loop models drop it and use the 12 minimal states.

*Loop breaking.* The controller is static: linearized it is a gain ``u = K y`` (4 x 12) from
the minimal measurement ``y = (p, v, theta, w)`` to ``u = (T, tau)``, and the closed loop is
``A_cl = A + B K C`` (positive feedback in these matrices). Breaking channel ``i`` at the plant
input (others closed) gives ``L_i(s) = -K_i C (sI - A - B_{-i} K_{-i} C)^{-1} B_i``; at the
plant output ``L_j(s) = -C_j (sI - A - B K_{:,-j} C_{-j})^{-1} B K_{:,j}``. The minus sign
makes ``L`` the loop transfer function of python-control's *negative*-feedback convention:
the closed loop is ``feedback(L, 1)`` with characteristic equation ``1 + L = 0``, which is the
convention of ``ct.stability_margins`` and ``ct.disk_margins``. Attitude measurements are
broken in ``theta`` (the body-frame rotation vector of the measured attitude: the controller
receives ``q0 ⊗ exp(theta / 2)``), rates in body axes, position and velocity in inertial axes.

*Margins.* Gain margins are reported in dB for every phase crossover (positive: the gain may
grow by that much; negative: it may shrink by that much); ``gm_db`` is the crossing nearest to
0 dB; crossings of open-loop integrators at w -> 0 are dropped. ``pm_deg`` is the phase
margin of smallest magnitude over all gain crossovers (python-control's value, wrapped to
(-180, 180]; a negative value on a stable loop means a phase *lead* destabilises, as on the
velocity and rate loops whose low-frequency crossover has phase +90 deg). The time-delay
margin is ``min_i (PM_i mod 360) / w_i`` over the gain crossovers (radians over rad/s).
Disk margins are the balanced ones (skew 0) of ``ct.disk_margins``; the multi-loop disk
margin perturbs all channels of a break point at once (mu upper bound, needs slycot; the
channels are first split into their coupled groups, see :func:`multiloop_disk_margin`).

*Verdict.* :func:`margin_verdict` judges every broken loop (balanced disk margin, delay
margin in samples) and the multi-loop disk margins against :class:`MarginThresholds`
(default 6 dB / 35 deg and 2 samples), on the sampled loop when there is one: see
:mod:`.verdict`. ``analyze_hover(controller="lee_se3")`` puts the geometric SE(3) baseline
in the same loop (:data:`LINEARIZABLE_CONTROLLERS`).

*Sampled data.* The controller runs at ``dt`` (default 0.01 s) behind a zero-order hold.
Because it has no states, the sampled loop is the ZOH discretisation of the 12-state plant
closed with the same gain ``K``; an optional one-sample computational delay adds ``z^-1`` on
every plant input. Discrete margins use the same conventions (frequencies in rad/s, delay
margin in s, also given in samples). The discrete delay margin is the phase-based one of
``L(e^{jw dt}) e^{-jw tau}``: exact for whole-sample delays ``z^-k``; an extra *fractional*
continuous delay in the sampled-data loop is not ``e^{-jw tau}`` on the discrete response (the
ZOH output shifts within a sample), so its true margin differs slightly (at hover 0.7 %
larger on tau[0], the reported value being the smaller). The phase crossover at the Nyquist
frequency (``z = -1``, real ``L``) is part of the discrete gain margins.

Modules: :mod:`.trim` (closed loop, trim, linearization), :mod:`.poles`, :mod:`.loops` (loop
models, broken loops, discretisation, w-plane), :mod:`.margins` (classical and disk margins),
:mod:`.hover` (:func:`analyze_hover`), :mod:`.sweeps` (sensitivity studies), :mod:`.report`
(report.json / report.md), :mod:`.verdict` (margins against floors) and :mod:`.figures` (the only one using matplotlib). Every public
name is re-exported here.

Beyond hover: :mod:`.along` linearizes the *sampled* loop along any reference, sample by
sample (:func:`linearize_along`), with the Floquet multipliers of a periodic reference's
orbit (:func:`floquet_multipliers`; machinery in :mod:`.along_map` and :mod:`.along_orbit`),
frozen-time margins against time (:mod:`.along_margins`), report and figures
(:mod:`.along_report`, :mod:`.along_figures`); :mod:`.robust` maps stability and margins
over a grid of plant uncertainty (:func:`robust_grid`).
"""

from __future__ import annotations

from ..errors import LinearizeInputError, TrimError
from .along import AlongLinearization, floquet_multipliers, linearize_along
from .along_margins import MarginsAlong, margins_along
from .common import INPUT_CHANNELS, MINIMAL_STATES, OUTPUT_CHANNELS, STATE_COORDS
from .figures import write_figures
from .hover import HoverAnalysis, SampledAnalysis, analyze_hover
from .loops import (
    LoopModel,
    discretize_loop_model,
    input_loop,
    input_loop_mimo,
    loop_model,
    output_loop,
    output_loop_mimo,
    unwarp,
    wplane,
)
from .margins import (
    DEFAULT_OMEGA,
    DiskMargin,
    LoopMargins,
    all_loop_margins,
    loop_components,
    loop_margins,
    multiloop_disk_margin,
)
from .poles import POLE_GROUPS, Pole, pole_summary, pole_table
from .report import build_report, render_markdown, write_report
from .robust import RobustGrid, RobustPoint, robust_grid
from .sweeps import SWEEP_DEFAULTS, SWEEP_RANGES, SweepPoint, sensitivity_sweeps, sweep, sweep_grids
from .trim import (
    LINEARIZABLE_CONTROLLERS,
    TRIM_TOL,
    Trim,
    closed_loop_jacobian,
    coordinate_map,
    hover_closed_loop,
    linearize_closed_loop,
    trim_hover,
)
from .verdict import LoopVerdict, MarginThresholds, MarginVerdict, margin_verdict

__all__ = [
    "DEFAULT_OMEGA",
    "INPUT_CHANNELS",
    "LINEARIZABLE_CONTROLLERS",
    "MINIMAL_STATES",
    "OUTPUT_CHANNELS",
    "POLE_GROUPS",
    "STATE_COORDS",
    "SWEEP_DEFAULTS",
    "SWEEP_RANGES",
    "TRIM_TOL",
    "AlongLinearization",
    "DiskMargin",
    "HoverAnalysis",
    "LinearizeInputError",
    "LoopMargins",
    "LoopModel",
    "LoopVerdict",
    "MarginThresholds",
    "MarginVerdict",
    "MarginsAlong",
    "Pole",
    "RobustGrid",
    "RobustPoint",
    "SampledAnalysis",
    "SweepPoint",
    "Trim",
    "TrimError",
    "all_loop_margins",
    "analyze_hover",
    "build_report",
    "closed_loop_jacobian",
    "coordinate_map",
    "discretize_loop_model",
    "floquet_multipliers",
    "hover_closed_loop",
    "input_loop",
    "input_loop_mimo",
    "linearize_along",
    "linearize_closed_loop",
    "loop_components",
    "loop_margins",
    "loop_model",
    "margin_verdict",
    "margins_along",
    "multiloop_disk_margin",
    "output_loop",
    "output_loop_mimo",
    "pole_summary",
    "pole_table",
    "render_markdown",
    "robust_grid",
    "sensitivity_sweeps",
    "sweep",
    "sweep_grids",
    "trim_hover",
    "unwarp",
    "wplane",
    "write_figures",
    "write_report",
]
