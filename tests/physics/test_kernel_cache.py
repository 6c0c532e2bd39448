"""The compiled kernels are cached for the machine, by the text of their module: a clone of the
same commit in another folder loads them, a change compiles them again."""

import importlib.util
import itertools
import shutil

from its_sim_node.physics import kernel_cache

KERNELS = """
import numba

from its_sim_node.physics import kernel_cache

kernel_cache.use(__file__)


@numba.jit(nopython=True, cache=True)
def scaled(x):
    return {factor} * x
"""
_names = itertools.count()


def _checkout(folder, factor=2.0):
    """Import a kernel module written into `folder` (as a clone would hold it); return its
    kernel after one call, and where numba put it."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "probe_kernels.py"
    path.write_text(KERNELS.format(factor=factor))
    # Python's own bytecode of the module is stamped with its source's mtime (in seconds) and
    # size, which a rewrite with another factor within the second keeps: read the source anew
    shutil.rmtree(folder / "__pycache__", ignore_errors=True)
    spec = importlib.util.spec_from_file_location(f"probe_kernels_{next(_names)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.scaled(1.5) == factor * 1.5
    return module.scaled


def _loaded(kernel) -> bool:
    """Whether the kernel came from the cache rather than the compiler."""
    hits, misses = sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values())
    assert hits + misses == 1
    return hits == 1


def test_a_second_clone_loads_what_the_first_compiled_and_a_change_compiles(tmp_path, monkeypatch):
    monkeypatch.setenv("ITS_KERNEL_CACHE", str(tmp_path / "cache"))
    first = _checkout(tmp_path / "clone1")
    assert not _loaded(first)
    assert first.stats.cache_path.startswith(str(tmp_path / "cache"))
    assert _loaded(_checkout(tmp_path / "clone2"))  # same text, another folder
    changed = _checkout(tmp_path / "clone3", factor=3.0)
    assert not _loaded(changed)
    assert changed.stats.cache_path != first.stats.cache_path  # beside it, not over it
    assert _loaded(_checkout(tmp_path / "clone4"))  # the first version is still there


def test_only_the_newest_versions_of_a_module_are_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("ITS_KERNEL_CACHE", str(tmp_path / "cache"))
    paths = [_checkout(tmp_path / "clone", factor=f).stats.cache_path for f in range(10)]
    kept = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert len(kept) == kernel_cache.KEEP
    assert kept == sorted(p.rpartition("/")[2] for p in paths[-kernel_cache.KEEP :])


def test_an_unwritable_root_leaves_numbas_own_place(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("ITS_KERNEL_CACHE", str(blocked / "cache"))
    kernel = _checkout(tmp_path / "clone")
    assert kernel.stats.cache_path == str(tmp_path / "clone" / "__pycache__")
