"""The built wheel is complete: it holds every source file, config and robot asset (and nothing else), and,
installed (not editable) into a fresh venv and run from a directory outside the repository, it imports from that
venv, loads a shipped config by name and the Panda's and the UR5-like arm's assets, and its CLI runs. ``-s`` prints
the wheel's file summary and the timings."""

import importlib.util
import os
import shutil
import subprocess
import sys
import time
import venv
import zipfile
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = {
    "torchfabrics": "torchfabrics",
    "envs": "torchfabrics/envs",
    "train": "torchfabrics/train",
    "configs": "torchfabrics/configs",
}  # repository folder -> place in the wheel (pyproject's package-dir)
NOT_SHIPPED = shutil.ignore_patterns(
    ".git", ".venv", "outputs", "build", "dist", "*.egg-info", "__pycache__", "*.pyc", ".*_cache"
)
CHECK = """
import sys
import numpy as np
from importlib.resources import files
import torchfabrics
from torchfabrics.robots import load_panda, load_ur5_like
from torchfabrics.train.config import CONFIG_DIR, load_config

site = sys.argv[1]
config = load_config("planar_arm_ppo", ["seed=1"])
assert (config.name, config.seed, config.env) == ("planar_arm_ppo", 1, "torchfabrics/PlanarArm-v0"), config
panda = load_panda()
ur5 = load_ur5_like()  # the second robot's URDF and fitted spheres, for torchfabrics/Reach-v0 and its config
assert len(ur5.spheres.links) == 24 and load_config("reach_ppo").env == "torchfabrics/Reach-v0"
surface = np.load(files("torchfabrics.robots") / "assets" / "panda_surface.npz")
modules = {n: getattr(m, "__file__", None) for n, m in sys.modules.items() if n.split(".")[0] == "torchfabrics"}
outside = {n: f for n, f in modules.items() if f is not None and not f.startswith(site)}
assert not outside and str(CONFIG_DIR).startswith(site), (outside, CONFIG_DIR)
print(f"torchfabrics from {torchfabrics.__file__}; configs from {CONFIG_DIR}; {len(modules)} modules, all there")
print(f"load_config('planar_arm_ppo'): {config.env}, {config.algo}; load_panda(): {type(panda).__name__}, "
      f"panda_surface.npz: {len(surface.files)} arrays")
"""


def run(args, cwd, env, log):
    start = time.perf_counter()
    out = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, f"{args} failed:\n{out.stdout}\n{out.stderr}"
    shown = ["<check script>" if "\n" in str(a) else str(a) for a in args]
    log.append(f"{time.perf_counter() - start:5.1f} s  (in {cwd}) {' '.join(shown)}")
    return out.stdout


@pytest.mark.slow
def test_the_wheel_installs_and_runs_from_anywhere(tmp_path):
    pytest.importorskip("pip")
    log: list[str] = []
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    src, dist, elsewhere = tmp_path / "src", tmp_path / "dist", tmp_path / "elsewhere"
    shutil.copytree(ROOT, src, ignore=NOT_SHIPPED)  # a clean tree: no stale build/ or egg-info in the repository
    isolation = ["--no-build-isolation"] if importlib.util.find_spec("setuptools") else []  # else: from PyPI
    run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", *isolation, "-w", dist, src], tmp_path, env, log)
    (wheel,) = dist.glob("torchfabrics-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())

    expected = {
        f"{place}/{path.relative_to(src / folder).as_posix()}"
        for folder, place in SOURCES.items()
        for path in (src / folder).rglob("*")
        if path.is_file()
    }
    info = {n for n in names if n.split("/")[0].endswith(".dist-info")}
    assert names - info == expected, (sorted(expected - names), sorted(names - info - expected))
    assert {n.split("/", 1)[1] for n in info} >= {"METADATA", "RECORD", "WHEEL", "entry_points.txt"}
    assert not any(n.startswith("tests/") or "/tests/" in n for n in names)
    kinds = Counter(n.rsplit("/", 1)[0] for n in sorted(names))
    print(f"\n{wheel.name}: {len(names)} files")
    for folder, count in sorted(kinds.items()):
        print(f"  {count:3d}  {folder}/")

    root = tmp_path / "venv"
    venv.create(root, with_pip=False, symlinks=os.name != "nt")
    python = root / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    run(
        [sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps", "--no-index", wheel],
        tmp_path,
        env,
        log,
    )  # pip's own runner: sees only the fresh venv's packages
    out = run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp_path, env, log)
    site = out.strip()
    # the dependencies come from the test's environment, whose .pth files (the editable install's finder among
    # them) are not processed: a path listed in a .pth file is only added to sys.path
    deps = [p for p in sys.path if Path(p).name in ("site-packages", "dist-packages")]
    (Path(site) / "_test_dependencies.pth").write_text("\n".join(deps) + "\n")

    elsewhere.mkdir()
    script = root / ("Scripts/torchfabrics.exe" if os.name == "nt" else "bin/torchfabrics")
    report = run([python, "-c", CHECK, site], elsewhere, env, log)
    usage = run([python, "-m", "torchfabrics.train", "--help"], elsewhere, env, log)
    train_usage = run([script, "train", "planar_arm_ppo", "--help"], elsewhere, env, log)
    tiny = ["--total-steps", "64", "--num-envs", "2", "--no-progress", "--out", "run"]
    tiny += [
        f"--set={s}"
        for s in (
            "hyperparams.n_steps=32",
            "hyperparams.batch_size=64",
            "hyperparams.n_epochs=1",
            "eval.every=0",
            "eval.episodes=1",
            "eval.final_episodes=1",
        )
    ]
    run([script, "train", "point_mass_ppo", *tiny], elsewhere, env, log)
    assert "usage: torchfabrics" in usage and "evaluate" in usage and "--total-steps" in train_usage
    assert (elsewhere / "run" / "summary.json").is_file() and not (ROOT / "run").exists()
    print(report + "\n".join(log).replace(str(tmp_path), "$TMP"))
