"""uwteleop.io: the one output-folder policy, atomic writes, figure saving, and results that rebuild their
configuration from the registry of configuration kinds (no upward import of a family)."""

from __future__ import annotations

import os
import struct
import subprocess
import sys

import pytest

from uwteleop import ConfigError, Trajectory
from uwteleop.io.figures import figure_bytes, save_figure
from uwteleop.io.files import atomic_write_bytes, atomic_write_text, prepare_out_dir


def test_out_dir_policy(tmp_path):
    out = prepare_out_dir(tmp_path / "a" / "b")                  # parents made
    assert out.is_dir()
    assert prepare_out_dir(out) == out                            # an empty folder is fine
    (out / "earlier.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"--out '.*b': not empty.*pass --force to") as err:
        prepare_out_dir(out)                                      # named by its flag: the flags
    assert "resume" not in str(err.value)                         # only a study can resume
    with pytest.raises(ConfigError, match=r"pass force=True to write over it, or resume=True to"):
        prepare_out_dir(out, resumable=True, label="output folder")   # a Python caller: the keywords
    assert prepare_out_dir(out, force=True) == out
    assert prepare_out_dir(out, resume=True) == out
    assert (out / "earlier.txt").read_text() == "x"               # accepting a folder deletes nothing
    with pytest.raises(ConfigError, match="exists and is not a folder"):
        prepare_out_dir(out / "earlier.txt", force=True)


def test_atomic_write_leaves_the_old_file_whole_on_failure(tmp_path):
    p = atomic_write_text(tmp_path / "f.txt", "old")
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask             # the usual mode, not mkstemp's 0600
    with pytest.raises(TypeError):
        atomic_write_bytes(p, object())                           # fails while writing the temporary
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]   # no temporary left behind


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])                      # IHDR: width, height [px]


def test_figure_saving(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 1.0))
    fig.subplots().plot([0, 1], [0, 1])
    path = save_figure(tmp_path / "f.png", fig)
    assert _png_size(path.read_bytes()) == (220, 110)            # figsize [in] x 110 dpi
    assert _png_size(figure_bytes(fig, dpi=50)) == (100, 50)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pfig, ax = plt.subplots(figsize=(2.0, 1.0))
    ax.plot([0, 1], [1, 0])
    n = pfig.number
    assert _png_size(figure_bytes(pfig, tight=True)) != (220, 110)   # the box of what is drawn
    assert n not in plt.get_fignums()                             # a pyplot figure is closed once saved


def test_ndof_run_rebuilds_its_config_without_importing_ndof_first(tmp_path):
    ndof = pytest.importorskip("uwteleop.ndof")
    traj = ndof.simulate("planar2-free", **{"sim.t_final": 0.01})
    path = traj.save(tmp_path / "run.npz")
    code = ("import sys; from uwteleop import Trajectory; t = Trajectory.load(sys.argv[1]); "
            "assert 'uwteleop.ndof' not in sys.modules; c = t.config; print(type(c).__name__, "
            "c.asmc.K_d)")
    res = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["NdofConfig", repr(traj.config.asmc.K_d)]
    assert Trajectory.load(path).config == traj.config


def test_unknown_family_is_a_clear_error():
    traj = Trajectory(t=None, signals={}, params={}, settings={"family": "quadruped"})
    with pytest.raises(ConfigError, match="family 'quadruped'.*known: 1dof"):
        _ = traj.config
