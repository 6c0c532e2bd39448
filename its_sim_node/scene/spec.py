"""Scene files: YAML -> `SceneSpec` (mirrors the file) -> `Simulation`.

The format is documented in the README ("Scene files"). Every value is SI: metres, seconds,
kilograms, newtons; angles in degrees. Errors name the file, the key path and what is allowed:
    SceneError: scenes/x.yaml: experiments[2].bending_stiffness = -1.0; must be finite and >= 0
No ROS here: the node and the tests use the same parser.
"""

from __future__ import annotations

import dataclasses
import inspect
import pathlib
import re
from typing import TYPE_CHECKING

import yaml

from ..errors import ControlError, MeshError, ParameterError, SceneError
from ..physics import Bounds, Cube, Material, Settings, Sphere, generators, load_mesh
from ..physics import parameters as specs
from ..physics.mesh import Mesh, rotation_from_degrees
from ..physics import terms
from ..physics.model import Model
from .text import parse_dof, yaml_problem

if TYPE_CHECKING:
    from ..physics import Simulation

SCENES_DIR = pathlib.Path(__file__).resolve().parents[2] / "scenes"
NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
FIGURE = re.compile(r"^[a-z_]+(:[0-9]+)?$")
DENSITY_LIMIT = 1e5  # [kg/m^3]


@dataclasses.dataclass(frozen=True)
class MeshSpec:
    """mesh: either `file` (relative to the scene file) or `generator` with its arguments;
    then `rotate` [deg about x, y, z, applied in that order] and `translate` [m]."""

    file: str | None
    generator: str | None
    arguments: dict
    rotate: tuple[float, float, float]
    translate: tuple[float, float, float]


PLATE_CONSTANTS = ("young_modulus", "poisson_ratio", "thickness")


@dataclasses.dataclass(frozen=True)
class ExperimentSpec:
    """plate_bending: the entry gives the material's constants (young_modulus, poisson_ratio,
    thickness) and no bending_stiffness, which then follows from them on the scene's mesh
    (the bending term's plate_stiffness, e.g. hinges.py's)."""

    name: str
    material: Material
    plate_bending: bool = False


@dataclasses.dataclass(frozen=True)
class PinSpec:
    vertex: int
    mask: int


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """A scene file, parsed and validated, as it reads."""

    name: str
    description: str
    path: str
    mesh: MeshSpec
    settings: Settings
    experiments: tuple[ExperimentSpec, ...]
    colliders: tuple
    bounds: Bounds | None
    pins: tuple[PinSpec, ...]
    spacing: tuple[float, float, float]  # display offset between experiments [m]
    duration: float  # simulated seconds a run of the scene lasts; 0: until stopped [s]
    density: float | None = None  # [kg/m^3] instead of total_mass: density * area * thickness
    figures: tuple[str, ...] = ()  # what `its sweep` reports of each run's last frame


def resolve_path(path: str | pathlib.Path) -> pathlib.Path:
    """A scene path as given, or relative to the shipped scenes/ folder (with or without
    .yaml)."""
    shipped = ", ".join(sorted(p.stem for p in SCENES_DIR.glob("*.yaml")))
    if not str(path).strip():
        raise SceneError(f"no scene given (an empty path); shipped scenes: {shipped}")
    path = pathlib.Path(path)
    candidates = [path, SCENES_DIR / path]
    if path.name:  # "." and "/" have no name to give a suffix
        candidates += [path.with_suffix(".yaml"), SCENES_DIR / path.with_suffix(".yaml")]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    if path.is_dir():
        raise SceneError(f"{path} is a folder; give a scene file (.yaml) or a shipped scene")
    raise SceneError(f"{path}: no such scene file; shipped scenes: {shipped}")


def load_scene(path: str | pathlib.Path) -> SceneSpec:
    """Read and validate a scene file (YAML)."""
    path = resolve_path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise SceneError(f"{path}: not valid YAML: {yaml_problem(error)}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"{path}: cannot read: {error}") from None
    return parse_scene(data, source=str(path))


def parse_scene(data, *, source: str = "<scene>") -> SceneSpec:
    """Validate scene data (as loaded from YAML) into a SceneSpec."""
    r = _Reader(source)
    top = r.mapping(
        data,
        "",
        {
            "name",
            "description",
            "mesh",
            "globals",
            "experiments",
            "colliders",
            "bounds",
            "pins",
            "display",
            "duration",
            "figures",
        },
    )
    stem = pathlib.Path(source).stem
    name = r.name(top.get("name", stem if NAME.match(stem) else "scene"), "name")
    mesh = _mesh_spec(r, top.get("mesh"), "mesh")
    globals_ = dict(
        r.mapping(
            top.get("globals", {}),
            "globals",
            {f.name for f in dataclasses.fields(Settings)} | {"density"},
        )
    )
    density = None
    if "density" in globals_:
        if "total_mass" in globals_:
            r.fail("globals", "gives both density and total_mass; give one")
        density = r.number(globals_.pop("density"), "globals.density", minimum=0.0)
        if not 0.0 < density <= DENSITY_LIMIT:
            r.fail("globals.density", f"= {density:g}; must be > 0 and <= {DENSITY_LIMIT:g} kg/m^3")
    settings = r.build(Settings, globals_, "globals")
    experiments = _experiments(r, top.get("experiments"))
    if density is not None:
        thicknesses = {e.material.thickness for e in experiments}
        if len(thicknesses) > 1:
            r.fail(
                "globals.density",
                "needs one thickness for every experiment (the experiments share their "
                f"masses); they give {', '.join(f'{t:g}' for t in sorted(thicknesses))} m",
            )
    colliders = tuple(
        _collider(r, item, f"colliders[{i}]")
        for i, item in enumerate(r.sequence(top.get("colliders", []), "colliders"))
    )
    names = [c.name for c in colliders]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise SceneError(
                f"{source}: colliders[{i}].name = {n!r} is used twice; names must be unique"
            )
    bounds = None
    if top.get("bounds") is not None:
        b = r.mapping(top["bounds"], "bounds", {"lower", "upper"}, required={"lower", "upper"})
        bounds = r.build(Bounds, {"lower": b["lower"], "upper": b["upper"]}, "bounds")
    pins = tuple(
        _pin(r, item, f"pins[{i}]")
        for i, item in enumerate(r.sequence(top.get("pins", []), "pins"))
    )
    display = r.mapping(top.get("display", {}), "display", {"spacing"})
    spacing = r.vector(display.get("spacing", (1.5, 0.0, 0.0)), "display.spacing")
    duration = r.number(top.get("duration", 0.0), "duration", minimum=0.0)
    figures = tuple(
        r.figure(item, f"figures[{i}]")
        for i, item in enumerate(r.sequence(top.get("figures", []), "figures"))
    )
    return SceneSpec(
        name,
        str(top.get("description", "")),
        source,
        mesh,
        settings,
        experiments,
        colliders,
        bounds,
        pins,
        spacing,
        duration,
        density,
        figures,
    )


def parse_experiment(item, *, source: str = "<scene>") -> ExperimentSpec:
    """One entry of a scene's experiments, validated as parse_scene validates it (its errors
    name it experiments[0]): what a sweep checks of each combination beside the one scene."""
    return _experiments(_Reader(source), [item])[0]


def build_mesh(spec: SceneSpec) -> Mesh:
    """The scene's mesh, loaded or generated, then rotated and translated."""
    m = spec.mesh
    try:
        if m.file is not None:
            file = pathlib.Path(m.file)
            if not file.is_absolute():
                file = pathlib.Path(spec.path).parent / file
            mesh = load_mesh(file)
        else:
            mesh = generators.GENERATORS[m.generator](**m.arguments)
    except (MeshError, TypeError) as error:
        raise SceneError(f"{spec.path}: mesh: {error}") from None
    return mesh.transformed(rotation=rotation_from_degrees(m.rotate), translation=m.translate)


def build_simulation(spec: SceneSpec, mesh: Mesh | Model | None = None) -> Simulation:
    """Compile a scene into a Simulation with its initial pins; reset returns here. Bending
    stiffnesses given by the material's constants and a mass given by a density are worked
    out on the mesh here. mesh: the scene's mesh already built, or its Model (which never
    changes: runs of one scene may share it)."""
    # the step's modules load the compiled kernels: reading a scene file does not need them
    from ..physics import Simulation

    if isinstance(mesh, Model):
        model = mesh
    else:
        mesh = build_mesh(spec) if mesh is None else mesh
        try:
            model = Model.build(mesh)
        except MeshError as error:
            raise SceneError(f"{spec.path}: mesh: {error}") from None
    materials = {}
    for e in spec.experiments:
        material = e.material
        if e.plate_bending:
            k_b = terms.module(terms.BENDINGS, material.bending_model).plate_stiffness(
                model, material
            )
            material = dataclasses.replace(material, bending_stiffness=k_b)
        materials[e.name] = material
    settings = spec.settings
    if spec.density is not None:
        area = float(model.triangle_area.sum())
        mass = spec.density * area * spec.experiments[0].material.thickness
        try:
            settings = dataclasses.replace(settings, total_mass=mass)
        except ParameterError as error:
            raise SceneError(f"{spec.path}: globals.density gives a mesh of {error}") from None
    sim = Simulation(
        model,
        materials,
        settings,
        colliders=spec.colliders,
        bounds=spec.bounds,
    )
    for pin in spec.pins:
        if not 0 <= pin.vertex < sim.model.vertex_count:
            raise SceneError(
                f"{spec.path}: pins: vertex {pin.vertex} does not exist; the mesh "
                f"has vertices 0..{sim.model.vertex_count - 1}"
            )
        sim.pin(pin.vertex, pin.mask)
    sim.mark_initial()
    return sim


# ---------------------------------------------------------------------------------------------


class _Reader:
    """Type checks that name the file and the key path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, message: str):
        raise SceneError(f"{self.source}: {key + ' ' if key else ''}{message}")

    def mapping(self, value, key, allowed, *, required=()):
        if value is None and not required:
            return {}
        if not isinstance(value, dict):
            self.fail(key, f"must be a mapping, got {type(value).__name__}")
        unknown = sorted(set(map(str, value)) - set(allowed))
        if unknown:
            where = f"{key}." if key else ""
            self.fail("", f"unknown key {where}{unknown[0]}; allowed: {', '.join(sorted(allowed))}")
        missing = sorted(set(required) - set(value))
        if missing:
            self.fail(key, f"needs {', '.join(missing)}")
        return value

    def sequence(self, value, key):
        if value is None:
            return []
        if not isinstance(value, list):
            self.fail(key, f"must be a list, got {type(value).__name__}")
        return value

    def number(self, value, key, *, minimum=None):
        if isinstance(value, str):
            try:
                value = float(value)  # YAML 1.1 reads 1e-6 (no dot) as a string
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"= {value!r}; must be a number")
        if value != value or value in (float("inf"), float("-inf")):
            self.fail(key, f"= {value}; must be finite")
        if minimum is not None and value < minimum:
            self.fail(key, f"= {value}; must be >= {minimum}")
        return value

    def vector(self, value, key):
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            self.fail(key, f"= {value!r}; must be a list of three numbers")
        return tuple(float(self.number(v, f"{key}[{i}]")) for i, v in enumerate(value))

    def figure(self, value, key):
        """NAME or NAME:VERTEX (which names are known, its sweep says)."""
        if not isinstance(value, str) or not FIGURE.match(value):
            self.fail(
                key,
                f"= {value!r}; give a figure's name, or NAME:VERTEX for a vertex's (e.g. "
                "kinetic_energy, height:120)",
            )
        return value

    def name(self, value, key):
        if not isinstance(value, str) or not NAME.match(value):
            self.fail(
                key,
                f"= {value!r}; must start with a letter and hold only letters, "
                "digits and _ (it becomes part of topic names)",
            )
        return value

    def build(self, cls, values: dict, key):
        """cls(**values) with numbers coerced; a ParameterError becomes a SceneError at key."""
        kinds = {name: s.kind for name, s in specs.specs(cls).items()}
        coerced = {}
        for name, value in values.items():
            kind = kinds.get(name)
            if kind is tuple:
                coerced[name] = self.vector(value, f"{key}.{name}")
            elif kind in (int, float) and not isinstance(value, (list, dict)):
                coerced[name] = self.number(value, f"{key}.{name}")
            else:
                coerced[name] = value
        try:
            return cls(**coerced)
        except ParameterError as error:
            self.fail("", f"{key}: {error}")


def _mesh_spec(r: _Reader, value, key) -> MeshSpec:
    if value is None:
        r.fail("", "needs a mesh: {file: PATH} or {generator: NAME, ...}")
    if not isinstance(value, dict):
        r.fail(key, f"must be a mapping, got {type(value).__name__}")
    rotate = r.vector(value.get("rotate", (0, 0, 0)), f"{key}.rotate")
    translate = r.vector(value.get("translate", (0, 0, 0)), f"{key}.translate")
    if ("file" in value) == ("generator" in value):
        r.fail(key, "needs exactly one of file or generator")
    if "file" in value:
        r.mapping(value, key, {"file", "rotate", "translate"})
        return MeshSpec(str(value["file"]), None, {}, rotate, translate)
    generator = value["generator"]
    if generator not in generators.GENERATORS:
        r.fail(
            f"{key}.generator",
            f"= {generator!r}; allowed: {', '.join(sorted(generators.GENERATORS))}",
        )
    arguments = {k: v for k, v in value.items() if k not in ("generator", "rotate", "translate")}
    allowed = set(inspect.signature(generators.GENERATORS[generator]).parameters)
    r.mapping(arguments, key, allowed)
    for k, v in arguments.items():
        if not isinstance(v, str):
            arguments[k] = r.number(v, f"{key}.{k}")
    return MeshSpec(None, generator, arguments, rotate, translate)


def _experiments(r: _Reader, value) -> tuple[ExperimentSpec, ...]:
    items = r.sequence(value, "experiments")
    if not items:
        r.fail("", "needs at least one entry in experiments")
    allowed = {"name"} | {f.name for f in dataclasses.fields(Material)}
    result, names = [], set()
    for i, item in enumerate(items):
        key = f"experiments[{i}]"
        item = r.mapping(item, key, allowed, required={"name"})
        name = r.name(item["name"], f"{key}.name")
        if name in names:
            r.fail(f"{key}.name", f"= {name!r} is used twice; names must be unique")
        names.add(name)
        values = {k: v for k, v in item.items() if k != "name"}
        plate = "bending_stiffness" not in values and any(c in values for c in PLATE_CONSTANTS)
        if plate and "bending_model" not in values:  # a plate's constants: the plate's energy
            values["bending_model"] = terms.PLATE_BENDING
        material = r.build(Material, values, key)
        if plate and not terms.BENDINGS[material.bending_model].from_plate:
            plated = ", ".join(n for n, e in terms.BENDINGS.items() if e.from_plate)
            r.fail(
                key,
                "bending_stiffness follows from young_modulus, poisson_ratio and thickness only "
                f"for bending_model {plated}, not {material.bending_model}; give "
                "bending_stiffness",
            )
        result.append(ExperimentSpec(name, material, plate))
    return tuple(result)


def _collider(r: _Reader, item, key):
    item = r.mapping(
        item,
        key,
        {"name", "shape", "center", "radius", "half_size", "enabled"},
        required={"name", "shape", "center"},
    )
    name = r.name(item["name"], f"{key}.name")
    enabled = item.get("enabled", True)
    if not isinstance(enabled, bool):
        r.fail(f"{key}.enabled", f"= {enabled!r}; must be true or false")
    center = r.vector(item["center"], f"{key}.center")
    shape = item["shape"]
    try:
        if shape == "sphere":
            if "radius" not in item:
                r.fail(key, "needs radius [m] for a sphere")
            return Sphere(name, center, r.number(item["radius"], f"{key}.radius"), enabled)
        if shape == "cube":
            if "half_size" not in item:
                r.fail(key, "needs half_size [m] (half the edge length) for a cube")
            return Cube(name, center, r.number(item["half_size"], f"{key}.half_size"), enabled)
    except ParameterError as error:
        r.fail(key, str(error))
    r.fail(f"{key}.shape", f"= {shape!r}; allowed: sphere, cube")


def _pin(r: _Reader, item, key) -> PinSpec:
    item = r.mapping(item, key, {"vertex", "dof"}, required={"vertex"})
    vertex = item["vertex"]
    if isinstance(vertex, bool) or not isinstance(vertex, int) or vertex < 0:
        r.fail(f"{key}.vertex", f"= {vertex!r}; must be a vertex index >= 0")
    try:
        mask = parse_dof(item.get("dof", "xyz"))
    except ControlError as error:
        r.fail("", f"{key}.dof: {error}")
    return PinSpec(vertex, mask)
