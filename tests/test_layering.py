"""The layering of every folder, read from the import statements of every module (those inside
functions too): dependencies point one way, physics < scene < ros < recording < analysis <
app, and each outside library is imported only where its adapter lives."""

import ast
import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROS = {
    "rclpy",
    "its_msgs",
    "std_msgs",
    "std_srvs",
    "geometry_msgs",
    "builtin_interfaces",
    "rcl_interfaces",
    "diagnostic_msgs",
}
CORE = {
    "numpy",
    "scipy",
    "numba",
    "threadpoolctl",
    "meshio",
    "its_sim_node.errors",
    "its_sim_node.physics",
}
SCENE = CORE | {"yaml", "its_sim_node.scene"}
ROS_LAYER = SCENE | ROS | {"its_sim_node.ros"}
RECORDING = ROS_LAYER | {"mcap", "mcap_ros2", "zstandard", "lz4", "its_sim_node.recording"}
ANALYSIS = {
    "numpy",
    "numba",  # the histogram compression's passes
    "its_sim_node.errors",
    "its_sim_node.physics",
    "its_sim_node.recording.packing",  # the cache packs as recordings do (plain numpy)
    "its_analysis_node.analysis",
}
# folder: the outside libraries and project packages its modules may import (stdlib always)
ALLOWED = {
    "its_sim_node": {"its_sim_node.errors", "its_sim_node.ros"},  # __main__.py, errors.py
    "its_sim_node/physics": CORE,
    "its_sim_node/physics/terms": CORE,
    "its_sim_node/scene": SCENE,
    "its_sim_node/validation": SCENE | {"its_sim_node.validation"},
    "its_sim_node/ros": ROS_LAYER,
    "its_sim_node/recording": RECORDING,
    "its_analysis_node": {"its_analysis_node.nodes", "its_analysis_node.data"},
    "its_analysis_node/analysis": ANALYSIS,
    "its_analysis_node/view": ANALYSIS | {"rerun", "its_analysis_node.view"},
    "its_analysis_node/nodes": ROS_LAYER
    | ANALYSIS
    | {
        "rerun",
        "its_sim_node.recording",
        "its_analysis_node.view",
        "its_analysis_node.nodes",
    },
    "its_analysis_node/ui": ROS_LAYER | {"foxglove", "its_analysis_node.ui"},
    "its_analysis_node/data": RECORDING
    | {"pandas", "pyarrow", "matplotlib", "its_analysis_node.data"},
    "its_analysis_node/app": None,  # the top: anything of the project
}


def _modules():
    for package in ("its_sim_node", "its_analysis_node"):
        for path in sorted((ROOT / package).rglob("*.py")):
            yield path


def _folder(path: pathlib.Path) -> str:
    return str(path.parent.relative_to(ROOT))


def _imports(path: pathlib.Path) -> set[str]:
    """Every module name an import statement of the file names (inside functions too),
    relative ones made absolute; `from a.b import c` names a.b and a.b.c (a module or not)."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([module] if module else []))
            names |= {module} | {f"{module}.{a.name}" for a in node.names}
    return names


def _allowed(name: str, allowed: set[str]) -> bool:
    top = name.split(".")[0]
    if top in sys.stdlib_module_names or top == "__future__":
        return True
    return any(name == a or name.startswith(a + ".") or top == a for a in allowed)


def test_every_folder_has_a_rule():
    assert {_folder(p) for p in _modules()} == set(ALLOWED)


@pytest.mark.parametrize("path", list(_modules()), ids=lambda p: str(p.relative_to(ROOT)))
def test_module_imports_only_what_its_layer_may(path):
    allowed = ALLOWED[_folder(path)]
    if allowed is None:
        return
    bad = sorted(n for n in _imports(path) if not _allowed(n, allowed))
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_the_sim_package_never_imports_the_analysis_package():
    for path in (ROOT / "its_sim_node").rglob("*.py"):
        assert not any(n.startswith("its_analysis_node") for n in _imports(path)), path


def test_only_the_recording_layer_imports_mcap_and_only_ros_layers_message_types():
    for path in _modules():
        folder, names = _folder(path), _imports(path)
        tops = {n.split(".")[0] for n in names}
        if "mcap" in tops:
            assert folder == "its_sim_node/recording", path
        if tops & ROS:
            assert folder in {
                "its_sim_node/ros",
                "its_sim_node/recording",
                "its_analysis_node/nodes",
                "its_analysis_node/ui",
                "its_analysis_node/data",  # a recording's messages, decoded
                "its_analysis_node/app",
            }, path
        if "foxglove" in tops:
            assert folder == "its_analysis_node/ui", path


LIGHT = ("numba", "scipy")
# what a node that never steps a shell has no use for
STEP = (
    "its_sim_node.physics.kernels",
    "its_sim_node.physics.integrator",
    "its_sim_node.scene.session",
    "scipy.sparse",
)


@pytest.mark.parametrize(
    "module, absent",
    [
        ("its_analysis_node.app.cli", LIGHT),
        ("its_analysis_node.app.launcher", LIGHT),
        ("its_sim_node.recording.recorder", LIGHT),
        ("its_sim_node.ros.client", LIGHT),  # every command that talks to a running system
        ("its_sim_node.scene.spec", LIGHT),  # reading a scene file
        ("its_analysis_node.nodes.analysis", STEP),  # numba: the histogram's compression
        ("its_sim_node.ros.messages", STEP),  # the conversions every node uses
    ],
)
def test_what_does_not_step_starts_without_the_step(module, absent):
    """Every `its` command, each `its launch`, recorder and analysis node is a process of its
    own; none of them steps a shell, so none loads the step's kernels, nor numba and scipy
    where it compiles nothing (on this 2-core machine on 2026-12-21: 4.4 s of CPU of each
    `its pin`, 1.4 s without; importing the analysis node 1.1 s with the step, 0.6 without)."""
    code = f"import sys, {module}; print(sorted(m for m in {absent!r} if m in sys.modules))"
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert loaded.stdout.strip() == "[]", f"{module} loads {loaded.stdout.strip()}"


IMPORT_EFFECTS = """
import json, os, sys
import numba, numpy, scipy.linalg, threadpoolctl
blas = lambda: sorted({i["num_threads"] for i in threadpoolctl.threadpool_info()
                       if i["user_api"] == "blas"})
before = blas()
import its_sim_node.physics.simulation, its_sim_node.physics.multigrid
import its_sim_node.ros.node, its_sim_node.scene.session, its_analysis_node.nodes.analysis
seen = {"layer": numba.config.THREADING_LAYER, "blas": blas() == before,
        "dds": [v for v in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
                if v in os.environ]}
from its_sim_node.physics import threads
seen["side by side"] = threads.side_by_side()
seen["configured"] = threads.configure()
seen["after"] = {"layer": numba.config.THREADING_LAYER, "blas": blas(),
                 "side by side": threads.side_by_side()}
print(json.dumps(seen))
"""


def test_importing_changes_nothing_in_the_process_until_an_entry_point_sets_it_up():
    """Importing the physics core, the nodes and the session leaves numba's threading layer,
    BLAS's threads and the DDS profile as they were (a library user's process is theirs);
    threads.configure(), which the entry points call, sets the first two."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
    }
    done = subprocess.run(
        [sys.executable, "-c", IMPORT_EFFECTS], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen["layer"] == "default" and seen["blas"] and seen["dds"] == []
    assert not seen["side by side"]  # not set up: experiments step one after another
    assert seen["configured"]
    assert seen["after"] == {"layer": "threadsafe", "blas": [1], "side by side": True}


def _a_cycle(graph: dict[str, set[str]]) -> list[str]:
    """A cycle of the graph ({node: the nodes it points to}) as [a, b, ..., a], or []."""
    done, chain = set(), []

    def visit(node) -> list[str]:
        if node in chain:
            return chain[chain.index(node) :] + [node]
        if node in done:
            return []
        chain.append(node)
        for other in sorted(graph[node]):
            if cycle := visit(other):
                return cycle
        chain.pop()
        done.add(node)
        return []

    for node in sorted(graph):
        if cycle := visit(node):
            return cycle
    return []


def test_the_benchmarks_import_one_another_without_a_cycle():
    """benchmarks/ is a folder of scripts importing each other by name (those imports inside
    functions too): they form no cycle (run.py and realtime.py once imported each other)."""
    folder = ROOT / "benchmarks"
    scripts = {p.stem: p for p in folder.glob("*.py")}
    graph = {
        name: {n.split(".")[0] for n in _imports(path)} & set(scripts) - {name}
        for name, path in scripts.items()
    }
    cycle = _a_cycle(graph)
    assert not cycle, f"benchmarks import in a cycle: {' -> '.join(cycle)}"


def test_no_module_imports_itself_through_others():
    """No import cycle among the modules of both packages, counting imports inside functions
    (ros/node.py and ros/parts.py once imported each other, one of them inside a function)."""
    paths = {}
    for path in _modules():
        parts = path.relative_to(ROOT).with_suffix("").parts
        paths[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {m: _imports(p) & set(paths) - {m} for m, p in paths.items()}
    cycle = _a_cycle(graph)
    assert not cycle, f"an import cycle: {' -> '.join(cycle)}"


FUNCTION_LINES = 60  # the physics core's functions, each at most
CLASS_LINES = 300  # every class of the packages, at most


def _definitions(path: pathlib.Path, kinds):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, kinds):
            yield node.name, node.end_lineno - node.lineno + 1


def test_no_physics_function_over_60_lines_and_no_class_over_300():
    functions = (ast.FunctionDef, ast.AsyncFunctionDef)
    long = []
    for path in _modules():
        where = path.relative_to(ROOT)
        if str(where).startswith("its_sim_node/physics/"):
            long += [
                f"{where}: {name}() {lines}"
                for name, lines in _definitions(path, functions)
                if lines > FUNCTION_LINES
            ]
        long += [
            f"{where}: class {name} {lines}"
            for name, lines in _definitions(path, ast.ClassDef)
            if lines > CLASS_LINES
        ]
    assert not long, f"over {FUNCTION_LINES} / {CLASS_LINES} lines: {long}"


def test_every_module_imports():
    """Every module of the two packages imports (a name one module takes from another that no
    longer has it fails here, not in a launched system's log)."""
    import importlib
    import pkgutil

    import its_analysis_node
    import its_sim_node

    failed = []
    for package in (its_sim_node, its_analysis_node):
        for module in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if module.name.endswith("__main__"):  # runs the program
                continue
            try:
                importlib.import_module(module.name)
            except Exception as error:  # noqa: BLE001 - every failure is the finding
                failed.append(f"{module.name}: {error!r}")
    assert not failed, failed
