"""Time integration of one experiment: forward Euler and backward Euler, with adaptive steps.

`advance` moves a `State` forward by one frame (the requested time step of simulated time),
cutting the step where the thesis's adaptive rule asks (4.1.4). Work a scene does not need is
skipped: no Jacobians for explicit steps, no bending terms at zero bending constants, no
contact work without colliders or bounds, no force decomposition unless asked for.
"""

from __future__ import annotations

import functools

import numpy as np

from . import contacts as contact
from . import kernels, multigrid, terms
from .evaluation import Evaluation, helpers
from .model import Material, Model, Settings
from .solver import CgResult, ConstraintFilter, filtered_product, projected_start, solve
from .state import (
    Control,
    Environment,
    ForceBreakdown,
    NoTimer,
    PhaseTimer,
    Previous,
    State,
    StepReport,
    Workspace,
)

AXES = np.eye(3)
# Explicit frames report divergence once the energy exceeds its reference by this many times the
# scene's energy scale (see advance)
ENERGY_GROWTH_LIMIT = 1.0
# With preconditioner "auto", multigrid from this many vertices and this stiffness ratio on
# (the median over vertices of h^2 k / m, k the springs' stiffness at a vertex), block Jacobi
# below: where each is the faster on the benchmark sheet (docs/physics.md)
MULTIGRID_MIN_VERTICES = 900
MULTIGRID_MIN_RATIO = 1000.0
# From this stiffness ratio on, CG starts from the combination of the last two steps' velocity
# changes closest to the solution (`_projected_guess`), below from their linear extrapolation:
# where each took the fewer iterations on the benchmark sheet, counting the projection's two
# products (docs/physics.md)
PROJECTION_MIN_RATIO = 1000.0


def constraint_filter(control: Control, contacts: contact.Contacts) -> ConstraintFilter:
    """The filter of the pins' removed directions and the contacts' normals."""
    if not contacts.count:  # pins alone change rarely: build their filter once
        return _pin_filter(
            np.asarray(control.constrained, np.int64).tobytes(),
            np.asarray(control.masks, np.uint8).tobytes(),
        )
    return _filter_of(control.constrained, control.masks, contacts.vertex, contacts.normal)


@functools.lru_cache(maxsize=16)
def _pin_filter(constrained: bytes, masks: bytes) -> ConstraintFilter:
    return _filter_of(
        np.frombuffer(constrained, np.int64),
        np.frombuffer(masks, np.uint8),
        np.zeros(0, np.int64),
        np.zeros((0, 3)),
    )


def _filter_of(constrained, masks, contact_vertices, normals) -> ConstraintFilter:
    bits = np.array([1, 2, 4], np.uint8)
    rows, axes = np.nonzero(masks[:, None] & bits)
    vertices = np.concatenate([constrained[rows], contact_vertices])
    directions = np.concatenate([AXES[axes], normals])
    return ConstraintFilter.from_directions(vertices, directions)


def _smoothings(evaluation: Evaluation) -> tuple:
    """The matrices the multigrid may smooth, in the order a step tries them, as (pattern,
    assembling method): A lumped onto the edges; should that not be positive definite, A
    itself; should A not be, block Jacobi's CG finds and reports the indefinite direction."""
    model = evaluation.model
    return (
        (model.edge_pattern, evaluation.smoothing_matrix),
        (model.pattern, evaluation.matrix),
    )


def _solve_step(
    evaluation: Evaluation, h, constraints, prescribed, history, settings, timer, rhs=None
) -> CgResult:
    """The implicit step's solve, matrix-free, from an evaluation: A = M - h df/dv - h^2 df/dx
    and b = rhs(evaluation, elements), backward Euler's (Evaluation.rhs) unless given.
    history: the last two implicit steps' velocity changes, newest first, or None (see
    _first_guess)."""
    elements = evaluation.elements()
    b = evaluation.rhs(h, elements) if rhs is None else rhs(evaluation, elements)
    timer.mark("rhs")
    blocks = np.empty((evaluation.model.vertex_count, 3, 3))
    kernels.element_blocks(elements, h, blocks)
    options = dict(tolerance=settings.cg_tolerance, max_iterations=settings.cg_max_iterations)
    ratio = stiffness_ratio(blocks, evaluation.masses)
    project = history is not None and len(history) == 2 and ratio >= PROJECTION_MIN_RATIO
    guess = _first_guess(history)
    result = None
    model = evaluation.model
    chosen = uses_multigrid(settings, blocks, evaluation.masses, ratio)
    for pattern, matrix in _smoothings(evaluation) if chosen else ():
        try:
            grid = multigrid.Multigrid(pattern, matrix(h), constraints)
            timer.mark("preconditioner")
            result = multigrid.solve(
                elements,
                h,
                b,
                constraints,
                prescribed,
                guess,
                grid,
                history=history if project else None,
                **options,
            )
            break
        except multigrid.NotPositiveDefinite:
            continue
    if result is None:
        kernels.invert_blocks(blocks)
        timer.mark("preconditioner")
        if project:
            parts = multigrid.partition(model.vertex_count)
            guess = _projected_guess(
                filtered_product(elements, h, constraints),
                lambda u, v: float(multigrid.dot_serial(u, v, parts)),
                history,
                b,
                constraints,
                prescribed,
            )
        result = solve(
            elements, h, b, constraints, prescribed, guess, inverse_blocks=blocks, **options
        )
    timer.mark("cg")
    timer.cg_iterations += result.iteration_count
    return result


def uses_multigrid(
    settings: Settings, blocks: np.ndarray, masses: np.ndarray, ratio: float | None = None
) -> bool:
    """Whether a step's solve is preconditioned by multigrid: as settings.preconditioner says,
    and for "auto" where the system is large and stiff (see MULTIGRID_MIN_VERTICES). Decided
    from the step's own inputs alone, so a re-simulation decides the same. ratio: the
    stiffness_ratio of blocks and masses, if already taken."""
    if settings.preconditioner != "auto":
        return settings.preconditioner == "multigrid"
    if len(masses) < MULTIGRID_MIN_VERTICES:
        return False
    ratio = stiffness_ratio(blocks, masses) if ratio is None else ratio
    return ratio >= MULTIGRID_MIN_RATIO


def stiffness_ratio(blocks: np.ndarray, masses: np.ndarray) -> float:
    """The median over vertices of (trace of A's diagonal block / 3 m) - 1: about h^2 k / m."""
    trace = blocks[:, 0, 0] + blocks[:, 1, 1] + blocks[:, 2, 2]
    return _median(trace / (3.0 * masses)) - 1.0


def _median(values: np.ndarray) -> float:
    """np.median's value (NaN if any is), by one partition: a tenth of np.median's time on a
    small sheet's vertices (1.3 us against 12.8 at 121), where it was a twentieth of a step."""
    k = values.size // 2
    if values.size == 0 or np.isnan(values).any():
        return float("nan")
    if values.size % 2:
        return float(np.partition(values, k)[k])
    below, middle = np.partition(values, (k - 1, k))[k - 1 : k + 1]
    return float((below + middle) / 2.0)


def force_breakdown(
    model: Model,
    material: Material,
    settings: Settings,
    control: Control,
    state: State,
    *,
    workspace: Workspace | None = None,
) -> ForceBreakdown:
    """Membrane, bending and total force on every vertex at the state.

    For the implicit integrator the evaluation includes the Jacobians and is kept in the
    workspace: the next step starts from exactly this state and these inputs and takes it
    instead of evaluating them again (what a published frame's forces would otherwise cost
    twice)."""
    implicit = INTEGRATORS[settings.integrator].jacobian
    evaluation = Evaluation(
        model,
        material,
        settings,
        control,
        state.positions,
        state.velocities,
        jacobian=implicit,
        decompose=True,
    )
    if implicit and workspace is not None:
        key = (state.positions, state.velocities, model, material, settings, control)
        workspace.kept = (key, evaluation)
    return evaluation.breakdown


class BackwardEuler:
    """Baraff & Witkin's linearised backward Euler (1998): one solve of
    (M - h df/dv - h^2 df/dx) dv = h (f0 + h df/dx v0) a step, then x1 = x0 + h v1. Its CG
    starts from the last steps' velocity changes, which it keeps in the state."""

    name = "implicit"
    jacobian = True  # its evaluations keep the Jacobians' terms
    watches_energy = False

    def trial(self, start, h, constraints, prescribed, state, settings, timer) -> "Trial":
        x0, v0 = state.positions, state.velocities
        timer.mark("other")
        evaluation = start.evaluation(jacobian=True)
        timer.mark("forces")
        evaluation, result, clamped = _implicit_solve(
            evaluation, h, h, constraints, prescribed, state, settings, timer
        )
        start.keep(evaluation)  # clamped, if it had to be: a retry starts from that
        dv = result.x.reshape(-1, 3)
        v1 = v0 + dv
        x1 = x0 + h * v1
        return Trial(dv, x1, v1, _cg(result), clamped)

    def accepted(self, state: State, trial: "Trial", h: float) -> None:
        _keep_acceleration(state, trial.dv, h)
        state.previous = None

    def position_step(self, state: State, h: float) -> float:
        """[s] the factor of v1 in a step's position change: x1 = x0 + h v1."""
        return h


def _implicit_solve(
    evaluation, h, h_system, constraints, prescribed, state, settings, timer, rhs=None
):
    """The implicit solve of a step of h seconds whose system is backward Euler's at step
    h_system (see _solve_step): (the evaluation solved from, its CgResult, 1 if it was solved
    again with the compression clamp else 0)."""
    history = _history(state, h)
    timer.mark("other")
    solve_with = functools.partial(
        _solve_step,
        h=h_system,
        constraints=constraints,
        prescribed=prescribed,
        history=history,
        settings=settings,
        timer=timer,
        rhs=rhs,
    )
    result = solve_with(evaluation)
    if result.indefinite and not settings.clamp_compression:
        # Compression turned the exact Jacobian indefinite: the linearisation has no meaning
        # there; solve this step with the clamp.
        evaluation = evaluation.clamped()
        return evaluation, solve_with(evaluation), 1
    return evaluation, result, 0


def _cg(result: CgResult) -> tuple:
    return (result.iteration_count, result.residual_norm, result.converged)


def _keep_acceleration(state: State, dv: np.ndarray, h: float) -> None:
    state.previous_acceleration = state.acceleration
    state.acceleration = dv / h


# A step more than this many times the one before is taken by backward Euler: variable-step
# BDF2 is zero-stable only for ratios below 1 + sqrt(2) (Grigorieff 1983), and a frame's short
# last step followed by a full one can give any ratio
BDF2_MAX_STEP_RATIO = 2.0


def bdf2_coefficients(ratio: float) -> tuple[float, float, float]:
    """(a1, a2, beta) of the variable-step BDF2 for a step `ratio` times the one before:
    y1 = a1 y0 + a2 y_before + beta h y1' (a1 + a2 = 1). At ratio 1: (4/3, -1/3, 2/3); exact
    for polynomials of degree two at any ratio."""
    w = ratio
    return (1.0 + w) ** 2 / (1.0 + 2.0 * w), -(w * w) / (1.0 + 2.0 * w), (1.0 + w) / (1.0 + 2.0 * w)


class BDF2:
    """The two-step backward differentiation formula with variable steps (Choi & Ko 2002 for
    cloth): with (a1, a2, beta) = bdf2_coefficients(h / h_before) and H = beta h,

        x1 = x0 + a2 (x_before - x0) + H v1,  M (v1 - v0 - a2 (v_before - v0)) = H f(x1, v1).

    One linear solve a step: one Newton step from the prediction that the velocity stays,
    x_p = x0 + a2 (x_before - x0) + H v0 and v_p = v0, with the forces and Jacobians there
    (K = df/dx, D = df/dv at x_p). Then x1 - x_p = H dv, and the system is backward Euler's at
    step H,

        (M - H D - H^2 K) dv = H f(x_p, v0) + a2 M (v_before - v0),

    so the constraint filter, the drag, both preconditioners and the multigrid serve it
    unchanged. (A prediction part of the way along the velocity's extrapolation was more
    accurate early on but fed the undamped sheet energy: docs/physics.md.) Linearised about
    (x0, v0) instead, every inexact part of the Jacobians (the compression clamp, the hinges'
    Gauss-Newton blocks) and the stiff springs' curvature would leave an O(h^2) error a step:
    first order (docs/physics.md has the measurements). Removed directions (pins, contacts)
    keep their position, as backward Euler's do. A step with no step before it
    (State.previous is None) or more than BDF2_MAX_STEP_RATIO times it is backward Euler's.
    It evaluates nothing at (x0, v0), except for such a step (or where a contact's release asks
    for the forces there)."""

    name = "bdf2"
    jacobian = False  # at the state a step starts from: its own are at the prediction
    watches_energy = False

    def trial(self, start, h, constraints, prescribed, state, settings, timer) -> "Trial":
        before = state.previous
        if before is None or h > BDF2_MAX_STEP_RATIO * before.step:
            return BACKWARD_EULER.trial(start, h, constraints, prescribed, state, settings, timer)
        _, a2, beta = bdf2_coefficients(h / before.step)
        big_h = beta * h
        x0, v0 = state.positions, state.velocities
        # shift: the history's position from x0 (x1 = x0 + shift + H v1), x_p, inertia
        shift, x_p, inertia = start_of_step = np.empty((3, v0.size))
        kernels.bdf2_prediction(
            x0.reshape(-1),
            v0.reshape(-1),
            before.positions.reshape(-1),
            before.velocities.reshape(-1),
            start.model.masses(start.settings.total_mass),
            a2,
            big_h,
            start_of_step,
        )
        timer.mark("other")
        at_prediction = start.evaluation_at(x_p.reshape(-1, 3), v0)
        timer.mark("forces")

        def rhs(e, elements):
            b = big_h * e.force.reshape(-1)
            b += inertia
            return b

        _, result, clamped = _implicit_solve(
            at_prediction, h, big_h, constraints, prescribed, state, settings, timer, rhs
        )
        dv = result.x.reshape(-1, 3)
        v1 = v0 + dv
        x1 = np.empty(x0.shape)  # C order: its flat view is what the kernel writes
        kernels.bdf2_positions(
            x0.reshape(-1),
            shift,
            v1.reshape(-1),
            big_h,
            constraints.index,
            np.ascontiguousarray(constraints.projector),
            x1.reshape(-1),
        )
        return Trial(dv, x1, v1, _cg(result), clamped)

    def accepted(self, state: State, trial: "Trial", h: float) -> None:
        _keep_acceleration(state, trial.dv, h)
        state.previous = Previous(state.positions, state.velocities, h)

    def position_step(self, state: State, h: float) -> None:
        """None: its vertices entering an obstacle are projected onto it after the step, as
        before. Landed within the solve (with H = beta h), the demo's stiff cylinder gained more
        energy at its impact than projected (90 J against 48 J from 5.9 J): not understood yet."""
        return None


class ExplicitEuler:
    """Forward Euler: v1 = v0 + h f0 / m (filtered by the constraints), x1 = x0 + h v0. It adds
    energy to every undamped oscillation, so its frames are watched (EnergyWatch)."""

    name = "explicit"
    jacobian = False
    watches_energy = True

    def trial(self, start, h, constraints, prescribed, state, settings, timer) -> "Trial":
        x0, v0 = state.positions, state.velocities
        timer.mark("other")
        evaluation = start.evaluation(jacobian=False)
        timer.mark("forces")
        free = constraints.apply(h * evaluation.force / evaluation.masses[:, None])
        dv = free + prescribed.reshape(-1, 3)
        return Trial(dv, x0 + h * v0, v0 + dv, None, 0)

    def accepted(self, state: State, trial: "Trial", h: float) -> None:
        state.previous = None

    def position_step(self, state: State, h: float) -> None:
        """None: x1 = x0 + h v0 does not follow the step's new velocities."""
        return None


BACKWARD_EULER = BackwardEuler()
INTEGRATORS = {i.name: i for i in (BACKWARD_EULER, ExplicitEuler(), BDF2())}


class Start:
    """The state a frame's next step starts from, with its inputs, and the evaluation there made
    when a trial or a contact's release first asks for it (BDF2's steps need none), kept for
    the retries of the step; `kept`, an evaluation of exactly these inputs made before."""

    def __init__(self, model, material, settings, control, x0, v0, kept=None):
        self.model, self.material, self.settings, self.control = model, material, settings, control
        self.x0, self.v0 = x0, v0
        self._evaluation = kept

    def evaluation(self, *, jacobian: bool) -> Evaluation:
        """The evaluation at (x0, v0), with the Jacobians' terms if `jacobian`."""
        if self._evaluation is None:
            self._evaluation = self.evaluation_at(self.x0, self.v0, jacobian=jacobian)
        elif jacobian and not self._evaluation.jacobian:
            self._evaluation = self._evaluation.with_jacobian()
        return self._evaluation

    def keep(self, evaluation: Evaluation) -> None:
        """Start the step's retries from this evaluation at (x0, v0) (a clamped one)."""
        self._evaluation = evaluation

    def evaluation_at(self, x, v, *, jacobian: bool = True) -> Evaluation:
        """An evaluation of these inputs at another state."""
        return Evaluation(
            self.model, self.material, self.settings, self.control, x, v, jacobian=jacobian
        )


class Trial:
    """One attempted step: the velocity change dv and the new x1, v1 (n, 3); cg: (iterations,
    residual, converged) of its solve or None; clamped: 1 if it was solved again with the
    compression clamp."""

    def __init__(self, dv, x1, v1, cg, clamped):
        self.dv, self.x1, self.v1 = dv, x1, v1
        self.cg, self.clamped = cg, clamped
        self.finite = bool(np.isfinite(x1).all() and np.isfinite(v1).all())


class _Tally:
    """What a frame's steps add up to, for its StepReport."""

    def __init__(self, smallest: float):
        self.steps = self.rejected = self.clamped = 0
        self.smallest = smallest
        self.cg = (0, 0.0, True)

    def report(self, diverged: bool) -> StepReport:
        return StepReport(
            self.steps, self.rejected, self.smallest, diverged, *self.cg, self.clamped
        )


def adaptive_step(
    integrator, start, constraints, prescribed, state, settings, remaining, tally, timer
):
    """One step of at most `remaining` seconds by the adaptive rule (thesis 4.1.4): a trial
    whose largest free velocity change or position change exceeds its bound (or that is not
    finite) is retried with half the step, down to settings.min_time_step, where it is taken.
    Returns (trial, h, too_large)."""
    x0 = state.positions
    while True:
        h = min(state.time_step, remaining)
        if h == state.time_step:
            tally.smallest = min(tally.smallest, h)
        trial = integrator.trial(start, h, constraints, prescribed, state, settings, timer)
        tally.clamped += trial.clamped
        if trial.cg is not None:
            tally.cg = trial.cg
        free_change = trial.dv - prescribed.reshape(-1, 3)
        too_large = not trial.finite or (
            _max_norm(free_change) > settings.max_velocity_change
            or _max_norm(trial.x1 - x0) > settings.max_position_change
        )
        if too_large and settings.adaptive and h > settings.min_time_step * (1 + 1e-12):
            state.time_step = max(h / 2, settings.min_time_step)
            state.previous = None  # the retry is backward Euler's (BDF2's docstring)
            tally.rejected += 1
            continue
        return trial, h, too_large


class EnergyWatch:
    """Explicit frames' divergence watch. Forward Euler can gain energy slowly enough that no
    single step exceeds the adaptive bounds, so the mechanical energy is measured from a
    reference taken when the explicit integrator starts or any input (material, settings,
    pins, drag) changes (kept in the workspace), and a frame that ends more than
    ENERGY_GROWTH_LIMIT energy scales above it diverged (the scale: kinetic, elastic and drag
    energy at the reference plus the weight times the mesh's size)."""

    def __init__(self, model, material, settings, control, state, workspace):
        self.inputs = (model, material, settings, control)
        reference = workspace.energy_reference
        if reference is None or not _same_inputs(reference[0], *self.inputs):
            energy = mechanical_energy(*self.inputs, state.positions, state.velocities)
            scale = _energy_scale(*self.inputs, state)
            workspace.energy_reference = (self.inputs, energy, scale)
        _, self.energy, self.scale = workspace.energy_reference

    def diverged(self, state: State) -> bool:
        gained = mechanical_energy(*self.inputs, state.positions, state.velocities) - self.energy
        return not gained <= ENERGY_GROWTH_LIMIT * self.scale


def advance(
    model: Model,
    material: Material,
    settings: Settings,
    environment: Environment,
    control: Control,
    state: State,
    *,
    workspace: Workspace | None = None,
    timer: PhaseTimer | None = None,
) -> StepReport:
    """Advance the state by one frame of settings.time_step simulated seconds, in place, with
    the integrator settings.integrator names (INTEGRATORS).

    Each step takes min(current step, time left in the frame) by the adaptive rule
    (`adaptive_step`); at the floor a step that still exceeds the bounds is taken and reported
    as diverged. After an accepted step the current step grows by step_growth toward the
    requested one. A step that produces non-finite values is never applied. An integrator that
    watches its energy has its frame checked by EnergyWatch.

    workspace: what the experiment keeps between steps to save work (a fresh one when None);
    timer: a PhaseTimer that accumulates the time of each phase (the benchmarks' view).
    """
    workspace = Workspace() if workspace is None else workspace
    timer = NoTimer() if timer is None else timer
    # A diverging run overflows; that is detected below and reported, not printed by numpy.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        report = _frame(model, material, settings, environment, control, state, workspace, timer)
    timer.mark("other")
    timer.steps += report.step_count
    return report


def _frame(model, material, settings, environment, control, state, workspace, timer):
    timer.start()
    integrator = INTEGRATORS[settings.integrator]
    if not settings.adaptive:
        state.time_step = settings.time_step
    state.time_step = min(state.time_step, settings.time_step)
    pinned = control.fully_pinned(model.vertex_count)
    remaining = settings.time_step
    tally = _Tally(state.time_step)
    watch = None
    if integrator.watches_energy:
        watch = EnergyWatch(model, material, settings, control, state, workspace)
    else:
        workspace.energy_reference = None
    diverged = False
    while remaining > 1e-12 * settings.time_step:
        x0, v0 = state.positions, state.velocities
        timer.mark("other")
        kept = _reuse(workspace, state, model, material, settings, control)
        start = Start(model, material, settings, control, x0, v0, kept)
        held = state.contacts
        if held.count:  # a contact is released where the forces at x0 pull it off
            force = start.evaluation(jacobian=integrator.jacobian).force
            timer.mark("forces")
            held = contact.release(held, force, settings.contact_release_force)
        constraints = constraint_filter(control, held)
        prescribed = constraints.removed(-v0).reshape(-1)  # stop removed directions
        trial, h, too_large = adaptive_step(
            integrator,
            start,
            constraints,
            prescribed,
            state,
            settings,
            remaining,
            tally,
            timer,
        )
        diverged = diverged or too_large
        if not trial.finite:
            break
        if environment.active:
            timer.mark("other")
            trial, held = _contacts(integrator, start, trial, h, held, environment, ~pinned, state)
            timer.mark("contacts")
        integrator.accepted(state, trial, h)  # sees the state the step started from
        state.positions, state.velocities = trial.x1, trial.v1
        state.contacts = held
        state.time += h
        remaining -= h
        tally.steps += 1
        if settings.adaptive and not too_large:
            state.time_step = min(settings.time_step, state.time_step * settings.step_growth)
    if watch is not None and not diverged:
        diverged = watch.diverged(state)
    state.frame += 1
    return tally.report(diverged)


def _contacts(integrator, start, trial, h, held, environment, free, state):
    """(the trial, the contacts after it): the trial's vertices on the obstacles' surfaces, their
    inward motion stopped (contacts.resolve), the trial first landed on them (`_landed`)."""
    trial, held = _landed(integrator, start, trial, h, held, environment, free, state)
    obstacles = environment.colliders, environment.bounds
    return trial, contact.resolve(trial.x1, trial.v1, held, *obstacles, free=free)


def _landed(integrator, start, trial, h, held, environment, free, state):
    """(the trial, the contacts to hold): where the trial took vertices into an obstacle they
    did not touch when it started, the step solved again with each such vertex's normal
    velocity prescribed so that it ends the step on the surface, the rest solved with it.
    Projected there after the step instead, a vertex stretched the springs around it by the
    depth it went in, storing k d^2 / 2 of energy the fall never gave: 5.8 J became 61 J at the
    impact of the demo's stiff cylinder (k = 1e5 N/m, d up to 2.4 cm a step). Backward Euler's
    steps only (`position_step`): forward Euler's positions do not follow its new velocities,
    and BDF2's landed steps gained energy too (BDF2.position_step); theirs are projected."""
    step = integrator.position_step(state, h)
    if step is None:
        return trial, held
    x, v = trial.x1.copy(), trial.v1.copy()
    found = contact.resolve(x, v, held, environment.colliders, environment.bounds, free=free)
    depth = np.linalg.norm(x[found.vertex] - trial.x1[found.vertex], axis=1)
    landing = found.select(~np.isin(found.vertex, held.vertex) & (depth > 0.0))
    if not landing.count:
        return trial, held
    both = contact.Contacts(
        np.concatenate([held.vertex, landing.vertex]),
        np.concatenate([held.normal, landing.normal]),
        np.concatenate([held.obstacle, landing.obstacle]),
    )
    constraints = constraint_filter(start.control, both)
    prescribed = constraints.removed(-start.v0).reshape(-1, 3)
    # each one's gap at the start along the normal, closed within the step's position change
    gap = np.einsum("ij,ij->i", start.x0[landing.vertex] - x[landing.vertex], landing.normal)
    np.add.at(prescribed, landing.vertex, -np.maximum(gap, 0.0)[:, None] * landing.normal / step)
    again = integrator.trial(
        start, h, constraints, prescribed.reshape(-1), state, start.settings, NoTimer()
    )
    return (again, both) if again.finite else (trial, held)


def _reuse(workspace: Workspace, state: State, model, material, settings, control):
    """The evaluation force_breakdown kept, if it was made of exactly these inputs."""
    kept, workspace.kept = workspace.kept, None
    if kept is None:
        return None
    key, evaluation = kept
    same = (
        key[0] is state.positions
        and key[1] is state.velocities
        and _same_inputs(key[2:], model, material, settings, control)
    )
    needs = INTEGRATORS[settings.integrator].jacobian
    return evaluation if same and (evaluation.jacobian or not needs) else None


def _same_inputs(inputs: tuple, model, material, settings, control) -> bool:
    return (
        inputs[0] is model
        and inputs[1] == material
        and inputs[2] == settings
        and inputs[3].same_as(control)
    )


def _history(state: State, h: float) -> tuple | None:
    """The last two implicit steps' accelerations times this step's h, newest first (the
    last one alone after the first such step), or None before any: velocity changes of this
    step's size, from which CG's first guess is made."""
    a, before = state.acceleration, state.previous_acceleration
    if a is None:
        return None
    return (h * a,) if before is None else (h * a, h * before)


def _first_guess(history: tuple | None):
    """CG's first guess for dv at soft steps: the velocity change extrapolated linearly from
    the last two (a quarter fewer iterations than the last one alone on the swinging sheet
    at dt = 1 ms); any guess is safe, CG converges from anywhere."""
    if history is None:
        return None
    return history[0] if len(history) == 1 else 2.0 * history[0] - history[1]


def _projected_guess(product, dot, history, b, constraints, prescribed):
    """CG's first guess at stiff steps (block Jacobi's; the multigrid solve makes its own, see
    multigrid.solve): the prescribed part plus the combination of the last two velocity
    changes (filtered) closest to the solution in A's energy norm (solver.projected_start),
    or their extrapolation where there is none.

    Why: at a large step the linearised step leaves an error in the stiff springs that the
    next step corrects, so successive velocity changes alternate about the smooth motion and
    the extrapolation doubles that error (on the swinging sheet at dt = 1/60 s it started
    further from the solution than zero does); the projection weighs the two by what A says,
    and the extrapolation is one of the combinations it chooses from. product(v): S A v (for
    any v: it also gives the prescribed part's S A z); dot: the sum CG uses."""
    target = constraints.apply(b)
    if prescribed.any():
        target -= product(prescribed)
    start = projected_start(history, product, target, prescribed, constraints, dot)
    return _first_guess(history) if start is None else start[0]


def elastic_energy(
    model: Model, material: Material, x: np.ndarray, pinned: np.ndarray | None = None
) -> float:
    """Membrane and bending energy at positions x [J] (damping stores none), pinned (n,) bool
    the fully pinned vertices (terms.At); compiled, since the explicit integrator's divergence
    watch evaluates it every frame (its numpy twin is in tests/oracles.py)."""
    _, elements = helpers(model)
    x = np.ascontiguousarray(x, float)
    return terms.elastic_energy(terms.At(model, elements, material, x, pinned=pinned))


def mechanical_energy(
    model: Model,
    material: Material,
    settings: Settings,
    control: Control,
    x,
    v,
    *,
    gravity: bool = True,
) -> float:
    """Kinetic, elastic, gravitational (zero at the origin) and drag spring energy [J]: what an
    undamped step without contacts keeps constant."""
    masses = model.masses(settings.total_mass)
    energy = 0.5 * float(np.einsum("i,ij,ij->", masses, v, v))
    pinned = control.fully_pinned(model.vertex_count) if len(control.constrained) else None
    energy += elastic_energy(model, material, x, pinned)
    if gravity:
        energy -= float(np.einsum("i,ij,j->", masses, x, np.asarray(settings.gravity)))
    if control.drag_vertex >= 0:
        d = x[control.drag_vertex] - np.asarray(control.drag_target)
        energy += 0.5 * control.drag_stiffness * float(d @ d)
    return energy


def _energy_scale(model, material, settings, control, state) -> float:
    """Kinetic, elastic and drag energy now plus the weight times the mesh's size [J]."""
    size = float(np.linalg.norm(np.ptp(model.rest_positions, axis=0)))
    weight = settings.total_mass * float(np.linalg.norm(settings.gravity))
    held = mechanical_energy(
        model, material, settings, control, state.positions, state.velocities, gravity=False
    )
    return held + weight * size + float(np.finfo(float).tiny)


def _max_norm(a: np.ndarray) -> float:
    return float(np.sqrt(np.max(np.einsum("ij,ij->i", a, a)))) if len(a) else 0.0
