"""Time integration of one experiment: forward Euler and backward Euler, with adaptive steps.

`advance` moves a `State` forward by one frame (the requested time step of simulated time),
cutting the step where the thesis's adaptive rule asks (4.1.4). Work a scene does not need is
skipped: no matrix for explicit steps, no bending terms at zero bending constants, no contact
work without colliders or bounds, no force decomposition unless asked for.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from . import contacts as contact
from . import kernels
from .model import Bounds, Material, Model, Settings
from .system import BlockPattern, CgResult, ConstraintFilter, Scatter

AXES = np.eye(3)
# Explicit frames report divergence once the energy exceeds its reference by this many times the
# scene's energy scale (see advance)
ENERGY_GROWTH_LIMIT = 1.0


@dataclasses.dataclass
class State:
    """What changes while one experiment runs.

    positions, velocities: (n, 3) [m], [m/s]; time: simulation time [s];
    time_step: the current adaptive step [s]; contacts: vertices held by a surface;
    acceleration, previous_acceleration: (n, 3) dv/h of the last two implicit steps [m/s^2],
    from which the next solve's first guess is extrapolated;
    frame: frames advanced since the start;
    energy_reference: (inputs, energy [J], scale [J]) the explicit integrator's divergence watch
    measures energy growth from, renewed whenever the inputs change.
    """

    positions: np.ndarray
    velocities: np.ndarray
    time: float
    time_step: float
    contacts: contact.Contacts = dataclasses.field(default_factory=contact.Contacts.empty)
    acceleration: np.ndarray | None = None
    previous_acceleration: np.ndarray | None = None
    frame: int = 0
    energy_reference: tuple | None = dataclasses.field(default=None, repr=False, compare=False)
    # the evaluation force_breakdown made at this state, for the next step (never copied)
    kept_evaluation: tuple | None = dataclasses.field(default=None, repr=False, compare=False)

    @classmethod
    def at_rest(cls, model: Model, settings: Settings) -> "State":
        x = np.array(model.rest_positions, dtype=float)
        return cls(x, np.zeros_like(x), 0.0, settings.time_step)

    def copy(self) -> "State":
        return dataclasses.replace(
            self,
            positions=self.positions.copy(),
            velocities=self.velocities.copy(),
            acceleration=None if self.acceleration is None else self.acceleration.copy(),
            previous_acceleration=None
            if self.previous_acceleration is None
            else self.previous_acceleration.copy(),
            kept_evaluation=None,
        )


@dataclasses.dataclass(frozen=True)
class Control:
    """User inputs shared by the experiments.

    constrained: (k,) vertices with removed directions; masks: (k,) bits x=1, y=2, z=4;
    drag_vertex: held vertex or -1; drag_target: its spring's fixed end in this experiment [m];
    drag_stiffness [N/m].
    """

    constrained: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    masks: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.uint8))
    drag_vertex: int = -1
    drag_target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_stiffness: float = 0.0

    def fully_pinned(self, n: int) -> np.ndarray:
        """(n,) bool: vertices with all three directions removed."""
        pinned = np.zeros(n, bool)
        pinned[self.constrained[self.masks == 7]] = True
        return pinned


@dataclasses.dataclass(frozen=True)
class Environment:
    """The colliders (spheres and cubes) and the world bounds (None: unbounded)."""

    colliders: tuple = ()
    bounds: Bounds | None = None

    @property
    def active(self) -> bool:
        return self.bounds is not None or any(c.enabled for c in self.colliders)


@dataclasses.dataclass(frozen=True)
class StepReport:
    """What advancing one frame did.

    step_count: steps taken; rejected_step_count: steps retried with half the step;
    smallest_step: the smallest adaptive step tried [s] (a step shortened only to land on
    the frame time does not count); diverged: a step at the floor still exceeded the bounds,
    or produced non-finite values (then it was not applied), or an explicit frame gained
    energy (forward Euler's instability: see `advance`);
    cg_*: the last implicit solve (0, 0.0, True for explicit);
    clamped_step_count: steps whose unclamped system was indefinite and were solved again with
    the compression clamp (only with clamp_compression off).
    """

    step_count: int
    rejected_step_count: int
    smallest_step: float
    diverged: bool
    cg_iterations: int
    cg_residual: float
    cg_converged: bool
    clamped_step_count: int = 0


@dataclasses.dataclass(frozen=True)
class ForceBreakdown:
    """Per-vertex forces at one state, (n, 3) each [N]: membrane and bending springs or hinges
    with their damping; total adds gravity and the drag spring."""

    membrane: np.ndarray
    bending: np.ndarray
    total: np.ndarray


class _Elements:
    """Per-model arrays the force kernels read, contiguous and built once."""

    def __init__(self, model: Model):
        self.edge_weight = np.ones(model.edge_count)
        self.opposite = np.ascontiguousarray(model.hinges[:, 2:])
        self.hinges = np.ascontiguousarray(model.hinges)


@functools.lru_cache(maxsize=8)
def _helpers(model: Model):
    """Scatter and element structures of a model, built on first use and kept with it."""
    return (Scatter(model.pattern, model.edges, model.hinges), _Elements(model))


_NO_SPRINGS = (
    np.zeros((0, 2), np.int64),
    np.zeros((0, 3)),
    np.zeros(0),
    np.zeros(0),
    0.0,
    0.0,
)
_NO_HINGES = (np.zeros((0, 4), np.int64), np.zeros((0, 4, 3)), np.zeros(0), np.zeros(0))
_NO_ELEMENTS = (np.zeros(0), _NO_SPRINGS, _NO_SPRINGS, _NO_HINGES, (-1, 0.0))


@dataclasses.dataclass
class _SpringSet:
    """One kind of spring in an evaluation: k = k_scale * weight, c = c_scale * weight, and
    with the Jacobian the direction u and the coefficient b of every spring's block."""

    pairs: np.ndarray
    weight: np.ndarray
    k_scale: float
    c_scale: float
    slots: np.ndarray
    u: np.ndarray
    b: np.ndarray


class _Evaluation:
    """Forces and Jacobian terms at one (x, v), reused by the retries of a rejected step.

    The compiled kernels (kernels.py) evaluate each element and sum its forces onto the
    vertices in one pass; forces.py holds their numpy twins, which the tests compare them with."""

    def __init__(self, model, material, settings, control, x, v, *, jacobian, decompose):
        scatter, elements = _helpers(model)
        self.model, self.scatter, self.jacobian = model, scatter, jacobian
        self.masses = model.masses(settings.total_mass)
        x = np.ascontiguousarray(x, float)
        v = np.ascontiguousarray(v, float)
        self.material, self.settings, self.control, self.x, self.v = (
            material,
            settings,
            control,
            x,
            v,
        )
        n = model.vertex_count
        clamp = settings.clamp_compression
        f_membrane = np.zeros((n, 3))
        self.springs = [
            self._springs(
                x,
                v,
                model.edges,
                model.edge_rest_length,
                elements.edge_weight,
                material.membrane_stiffness,
                material.membrane_damping,
                scatter.edge_slots if jacobian else None,
                clamp,
                f_membrane,
            )
        ]
        self.hinge_terms = None
        f_bending = None
        if material.has_bending and model.hinge_count:
            f_bending = np.zeros((n, 3))
            if material.bending_model == "spring":
                self.springs.append(
                    self._springs(
                        x,
                        v,
                        elements.opposite,
                        model.hinge_rest_length,
                        model.hinge_weight,
                        material.bending_stiffness,
                        material.bending_damping,
                        scatter.bending_spring_slots if jacobian else None,
                        clamp,
                        f_bending,
                    )
                )
            else:
                count = model.hinge_count
                shape = (count, 4, 3) if jacobian else (0, 4, 3)
                gradient, s_k, s_c = np.empty(shape), np.empty(shape[0]), np.empty(shape[0])
                kernels.hinge_forces(
                    x,
                    v,
                    elements.hinges,
                    model.hinge_rest_angle,
                    model.hinge_weight,
                    material.bending_stiffness,
                    material.bending_damping,
                    jacobian,
                    f_bending,
                    gradient,
                    s_k,
                    s_c,
                )
                if jacobian:
                    self.hinge_terms = (elements.hinges, gradient, s_k, s_c)
        total = f_membrane + self.masses[:, None] * np.asarray(settings.gravity)
        if f_bending is not None:
            total += f_bending
        self.drag_vertex, self.drag_stiffness = control.drag_vertex, control.drag_stiffness
        if self.drag_vertex >= 0:
            total[self.drag_vertex] -= self.drag_stiffness * (
                x[self.drag_vertex] - np.asarray(control.drag_target)
            )
        self.force = total
        self.breakdown = None
        if decompose:
            zero = np.zeros_like(total)
            self.breakdown = ForceBreakdown(
                f_membrane, zero if f_bending is None else f_bending, total
            )

    def _springs(self, x, v, pairs, rest, weight, k_scale, c_scale, slots, clamp, force):
        jacobian = slots is not None
        count = len(pairs) if jacobian else 0
        u, b = np.empty((count, 3)), np.empty(count)
        kernels.spring_forces(
            x, v, pairs, rest, weight, k_scale, c_scale, clamp, jacobian, force, u, b
        )
        return _SpringSet(pairs, weight, k_scale, c_scale, slots, u, b)

    def clamped(self) -> "_Evaluation":
        """The same evaluation with the compression clamp on (a positive definite system)."""
        return _Evaluation(
            self.model,
            self.material,
            dataclasses.replace(self.settings, clamp_compression=True),
            self.control,
            self.x,
            self.v,
            jacobian=True,
            decompose=self.breakdown is not None,
        )

    def elements(self) -> tuple:
        """The element terms the matrix-free kernels read (kernels.element_product)."""
        sets = [
            (t.pairs, t.u, t.b, t.weight, float(t.k_scale), float(t.c_scale)) for t in self.springs
        ]
        while len(sets) < 2:
            sets.append(_NO_SPRINGS)
        hinges = _NO_HINGES if self.hinge_terms is None else self.hinge_terms
        drag = (int(self.drag_vertex), float(self.drag_stiffness))
        return (self.masses, sets[0], sets[1], hinges, drag)

    def rhs(self, h: float, elements: tuple) -> np.ndarray:
        """b = h (f0 + h df/dx v0) (3n,) without the matrix."""
        kv = np.empty(self.v.size)
        kernels.element_product(elements, 0.0, 0.0, -1.0, self.v.reshape(-1), kv)
        return (h * (self.force.reshape(-1) + h * kv)).reshape(-1)

    def system(self, h: float):
        """The block values of A = M - h df/dv - h^2 df/dx and b = h (f0 + h df/dx v0)
        (Baraff & Witkin 1998, eq. 15), assembled by the compiled kernels: for the static
        solver, the reference ODE's Jacobian and the tests (a step never assembles A)."""
        s = self.scatter
        values = s.values_buffer  # reused: a fresh 10 MB array costs its page faults each time
        values.fill(0.0)
        kernels.add_diagonal(values, self.model.pattern.diagonal, self.masses)
        for t in self.springs:
            kernels.add_spring_system(values, t.slots, t.u, t.b, t.weight, t.k_scale, t.c_scale, h)
        if self.hinge_terms is not None:
            _, gradient, s_k, s_c = self.hinge_terms
            kernels.add_hinge_system(values, s.hinge_slots, gradient, s_k, s_c, h)
        if self.drag_vertex >= 0:
            d = self.model.pattern.diagonal[self.drag_vertex] * 9
            values[d + np.array([0, 4, 8])] += h * h * self.drag_stiffness
        return values, self.rhs(h, self.elements())


def solve(
    pattern: BlockPattern | None,
    values: np.ndarray | None,
    b: np.ndarray,
    constraints: ConstraintFilter,
    prescribed: np.ndarray,
    guess,
    settings: Settings,
    *,
    elements: tuple | None = None,
    h: float = 0.0,
    inverse_blocks: np.ndarray | None = None,
) -> CgResult:
    """A dv = b by the compiled modified PCG (kernels.py; system.modified_pcg is its twin),
    block Jacobi preconditioned (`inverse_blocks`, made by `preconditioner` if not given),
    warm-started from `guess` (n, 3) or zero.

    On the assembled matrix (pattern, values), or matrix-free with `elements` (an
    _Evaluation's elements() and the step h): A applied from the element terms
    (kernels.element_product), which at 101 x 101 saves the quarter of the step that
    assembling took; the tests compare the two."""
    if inverse_blocks is None:
        inverse_blocks = preconditioner(pattern, values, elements, h)
    if elements is None:
        indptr, indices, elements = pattern.indptr, pattern.indices, _NO_ELEMENTS
    else:
        indptr = indices = np.zeros(0, np.int32)
        values = np.zeros(0)
    x0 = np.zeros_like(b) if guess is None else np.ascontiguousarray(guess, float).reshape(-1)
    x, iterations, residual, converged, indefinite = kernels.modified_pcg(
        indptr,
        indices,
        values,
        elements,
        h,
        b,
        constraints.index,
        np.ascontiguousarray(constraints.projector),
        np.ascontiguousarray(prescribed),
        x0,
        inverse_blocks,
        settings.cg_tolerance,
        settings.cg_max_iterations,
    )
    return CgResult(x, int(iterations), float(residual), bool(converged), bool(indefinite))


def preconditioner(pattern, values, elements, h) -> np.ndarray:
    """CG's preconditioner: the inverses of A's 3 x 3 diagonal blocks (n, 3, 3), from the
    assembled values or, matrix-free, from the element terms.

    Blocks rather than the diagonal alone: a stiff spring couples a vertex's axes unless it
    lies along one of them, so once the benchmark sheet hangs and swings the blocks take a
    third fewer iterations than the diagonal (58 -> 39 at 101 x 101; docs/physics.md)."""
    if elements is None:
        blocks = values.reshape(-1, 3, 3)[pattern.diagonal].copy()
    else:
        blocks = np.empty((elements[0].shape[0], 3, 3))
        kernels.element_blocks(elements, h, blocks)
    kernels.invert_blocks(blocks)
    return blocks


def _solve_step(evaluation, h, constraints, prescribed, guess, settings) -> CgResult:
    """The implicit step's solve, matrix-free, from an evaluation."""
    elements = evaluation.elements()
    b = evaluation.rhs(h, elements)
    return solve(None, None, b, constraints, prescribed, guess, settings, elements=elements, h=h)


def _constraint_filter(control: Control, contacts: contact.Contacts) -> ConstraintFilter:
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


def force_breakdown(
    model: Model, material: Material, settings: Settings, control: Control, state: State
) -> ForceBreakdown:
    """Membrane, bending and total force on every vertex at the state.

    For the implicit integrator the evaluation includes the Jacobians and is kept with the
    state: the next step starts from exactly this state and these inputs and takes it instead
    of evaluating them again (what a published frame's forces would otherwise cost twice)."""
    implicit = settings.integrator == "implicit"
    evaluation = _Evaluation(
        model,
        material,
        settings,
        control,
        state.positions,
        state.velocities,
        jacobian=implicit,
        decompose=True,
    )
    if implicit:
        key = (state.positions, state.velocities, model, material, settings, control)
        state.kept_evaluation = (key, evaluation)
    return evaluation.breakdown


def advance(
    model: Model,
    material: Material,
    settings: Settings,
    environment: Environment,
    control: Control,
    state: State,
) -> StepReport:
    """Advance the state by one frame of settings.time_step simulated seconds, in place.

    Each step takes min(current step, time left in the frame). With settings.adaptive, a step
    whose largest free velocity change or position change exceeds its bound is rejected and
    retried with half the step down to settings.min_time_step; at the floor it is taken and
    reported as diverged. After an accepted step the current step grows by step_growth toward
    the requested one. A step that produces non-finite values is never applied.

    Forward Euler adds energy to every undamped oscillation whatever the step, and can do so
    slowly enough that no single step exceeds the bounds. So explicit frames also watch the
    mechanical energy: it is measured from a reference taken when the explicit integrator
    starts or any input (material, settings, pins, drag) changes, and a frame that ends more
    than ENERGY_GROWTH_LIMIT energy scales above it (the scale: kinetic, elastic and drag
    energy at the reference plus the weight times the mesh's size) reports divergence.
    """
    # A diverging run overflows; that is detected below and reported, not printed by numpy.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _advance(model, material, settings, environment, control, state)


def _advance(model, material, settings, environment, control, state) -> StepReport:
    if not settings.adaptive:
        state.time_step = settings.time_step
    state.time_step = min(state.time_step, settings.time_step)
    pinned = control.fully_pinned(model.vertex_count)
    collide = environment.active
    remaining = settings.time_step
    steps = rejected = clamped = 0
    smallest = state.time_step
    diverged = False
    cg = (0, 0.0, True)
    watch_energy = settings.integrator == "explicit"
    if watch_energy:
        reference = state.energy_reference
        if reference is None or not _same_inputs(reference[0], model, material, settings, control):
            energy = mechanical_energy(
                model, material, settings, control, state.positions, state.velocities
            )
            scale = _energy_scale(model, material, settings, control, state)
            state.energy_reference = ((model, material, settings, control), energy, scale)
    else:
        state.energy_reference = None
    while remaining > 1e-12 * settings.time_step:
        x0, v0 = state.positions, state.velocities
        implicit = settings.integrator == "implicit"
        evaluation = _reuse(state, model, material, settings, control) or _Evaluation(
            model, material, settings, control, x0, v0, jacobian=implicit, decompose=False
        )
        held = contact.release(state.contacts, evaluation.force, settings.contact_release_force)
        constraints = _constraint_filter(control, held)
        prescribed = constraints.removed(-v0).reshape(-1)  # stop removed directions
        while True:
            h = min(state.time_step, remaining)
            if h == state.time_step:
                smallest = min(smallest, h)
            if implicit:
                guess = _first_guess(state, h)
                result = _solve_step(evaluation, h, constraints, prescribed, guess, settings)
                if result.indefinite and not settings.clamp_compression:
                    # Compression turned the exact Jacobian indefinite: backward Euler's
                    # linearisation has no meaning there; solve this step with the clamp.
                    evaluation = evaluation.clamped()
                    result = _solve_step(evaluation, h, constraints, prescribed, guess, settings)
                    clamped += 1
                dv = result.x.reshape(-1, 3)
                v1 = v0 + dv
                x1 = x0 + h * v1
                cg = (result.iteration_count, result.residual_norm, result.converged)
            else:
                free = constraints.apply(h * evaluation.force / evaluation.masses[:, None])
                dv = free + prescribed.reshape(-1, 3)
                v1 = v0 + dv
                x1 = x0 + h * v0
            finite = bool(np.isfinite(x1).all() and np.isfinite(v1).all())
            free_change = dv - prescribed.reshape(-1, 3)
            too_large = not finite or (
                _max_norm(free_change) > settings.max_velocity_change
                or _max_norm(x1 - x0) > settings.max_position_change
            )
            if too_large and settings.adaptive and h > settings.min_time_step * (1 + 1e-12):
                state.time_step = max(h / 2, settings.min_time_step)
                rejected += 1
                continue
            break
        if too_large:
            diverged = True
        if not finite:
            break
        if collide:
            held = contact.resolve(
                x1, v1, held, environment.colliders, environment.bounds, free=~pinned
            )
        state.positions, state.velocities = x1, v1
        state.contacts = held
        if implicit:
            state.previous_acceleration = state.acceleration
            state.acceleration = dv / h
        state.time += h
        remaining -= h
        steps += 1
        if settings.adaptive and not too_large:
            state.time_step = min(settings.time_step, state.time_step * settings.step_growth)
    if watch_energy and not diverged:
        _, reference_energy, scale = state.energy_reference
        gained = (
            mechanical_energy(model, material, settings, control, state.positions, state.velocities)
            - reference_energy
        )
        diverged = not gained <= ENERGY_GROWTH_LIMIT * scale
    state.frame += 1
    return StepReport(steps, rejected, smallest, diverged, *cg, clamped)


def _reuse(state: State, model, material, settings, control) -> "_Evaluation | None":
    """The evaluation force_breakdown kept, if it was made of exactly these inputs."""
    kept, state.kept_evaluation = state.kept_evaluation, None
    if kept is None:
        return None
    key, evaluation = kept
    same = (
        key[0] is state.positions
        and key[1] is state.velocities
        and _same_inputs(key[2:], model, material, settings, control)
    )
    return evaluation if same and evaluation.jacobian else None


def _same_inputs(inputs: tuple, model, material, settings, control) -> bool:
    return (
        inputs[0] is model
        and inputs[1] == material
        and inputs[2] == settings
        and _same_control(inputs[3], control)
    )


def _same_control(a: Control, b: Control) -> bool:
    return (
        np.array_equal(a.constrained, b.constrained)
        and np.array_equal(a.masks, b.masks)
        and a.drag_vertex == b.drag_vertex
        and tuple(a.drag_target) == tuple(b.drag_target)
        and a.drag_stiffness == b.drag_stiffness
    )


def _first_guess(state: State, h: float):
    """CG's first guess for dv: the acceleration extrapolated linearly from the last two
    implicit steps, times h (a quarter fewer iterations than the last one alone on the
    swinging sheet); any guess is safe, CG converges from anywhere."""
    a, before = state.acceleration, state.previous_acceleration
    if a is None:
        return None
    return h * (a if before is None else 2.0 * a - before)


def elastic_energy(model: Model, material: Material, x: np.ndarray) -> float:
    """Membrane and bending energy at positions x [J] (damping stores none); compiled, since the
    explicit integrator's divergence watch evaluates it every frame (the numpy twins are
    forces.spring_energy and forces.discrete_shell_energy)."""
    _, elements = _helpers(model)
    x = np.ascontiguousarray(x, float)
    energy = kernels.spring_energy(
        x, model.edges, model.edge_rest_length, elements.edge_weight, material.membrane_stiffness
    )
    if material.bending_stiffness > 0 and model.hinge_count:
        if material.bending_model == "spring":
            energy += kernels.spring_energy(
                x,
                elements.opposite,
                model.hinge_rest_length,
                model.hinge_weight,
                material.bending_stiffness,
            )
        else:
            energy += kernels.hinge_energy(
                x,
                elements.hinges,
                model.hinge_rest_angle,
                model.hinge_weight,
                material.bending_stiffness,
            )
    return energy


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
    energy += elastic_energy(model, material, x)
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
