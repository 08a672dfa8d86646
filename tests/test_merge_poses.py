"""tools/merge_poses.py: concatenating pose libraries for the standing task."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "merge_poses.py"
KEYS = ("qpos", "qvel", "phase", "command", "ratio", "freq")


def load_tool():
    spec = importlib.util.spec_from_file_location("merge_poses", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write_lib(path: Path, n: int, offset: float, nq: int = 35) -> None:
    lib = {k: np.full((n,), offset + i, np.float32) for i, k in enumerate(KEYS[2:])}
    lib["qpos"] = np.full((n, nq), offset, np.float32)
    lib["qvel"] = np.full((n, 32), offset, np.float32)
    np.savez_compressed(path, **lib)


def test_merge_concatenates_in_order(tmp_path: Path) -> None:
    tool = load_tool()
    write_lib(tmp_path / "a.npz", 3, 0.0)
    write_lib(tmp_path / "b.npz", 5, 10.0)
    out = tmp_path / "out.npz"
    tool.main([str(out), str(tmp_path / "a.npz"), str(tmp_path / "b.npz")])
    lib = np.load(out)
    assert sorted(lib.files) == sorted(KEYS)
    assert lib["qpos"].shape == (8, 35)
    np.testing.assert_array_equal(lib["qpos"][:, 0], [0, 0, 0, 10, 10, 10, 10, 10])
    np.testing.assert_array_equal(lib["command"], [1] * 3 + [11] * 5)


def test_merge_rejects_mismatched_shapes(tmp_path: Path) -> None:
    tool = load_tool()
    write_lib(tmp_path / "a.npz", 3, 0.0)
    write_lib(tmp_path / "b.npz", 3, 0.0, nq=30)
    with pytest.raises(ValueError, match="qpos"):
        tool.merge([tmp_path / "a.npz", tmp_path / "b.npz"])


def test_merge_keeps_a_common_source_only(tmp_path: Path) -> None:
    """The merged library names the running policy only if every input names the same one."""
    from cassie_dash.dash.poses import save_poses
    from cassie_dash.tasks.stand import pose_library_source

    tool = load_tool()
    for name, weights in (("a", "w1"), ("b", "w1"), ("c", "w2")):
        write_lib(tmp_path / f"{name}.npz", 2, 0.0)
        lib = dict(np.load(tmp_path / f"{name}.npz"))
        save_poses(lib, tmp_path / f"{name}.npz", policy={"path": name, "weights": weights})
    out = tmp_path / "out.npz"
    tool.main([str(out), str(tmp_path / "a.npz"), str(tmp_path / "b.npz")])
    assert pose_library_source(out)["policy"] == {"path": "a", "weights": "w1"}
    assert np.load(out)["qpos"].shape == (4, 35)
    tool.main([str(out), str(tmp_path / "a.npz"), str(tmp_path / "c.npz")])
    assert pose_library_source(out) is None
