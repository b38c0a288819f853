"""The wheel: built from the source, installed outside the checkout, it finds every shipped card and scene."""
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = r"""
import sys, pathlib
target = pathlib.Path(sys.argv[1]).resolve()
import vida_bayes
assert pathlib.Path(vida_bayes.__file__).resolve().is_relative_to(target), vida_bayes.__file__
assert not any('__editable__' in type(f).__module__ for f in sys.meta_path), sys.meta_path
from vida_bayes.cards import MODELS_DIR, load_card
from vida_bayes.synthesis._card import load_scene_card
from vida_bayes.synthesis.scenes import SCENES
assert pathlib.Path(MODELS_DIR).resolve().is_relative_to(target), MODELS_DIR
models = sorted(p.stem for p in MODELS_DIR.glob('*.toml'))
for name in models:
    load_card(name)
for cls in SCENES.values():
    load_scene_card(cls)
import importlib.resources
assert importlib.resources.files('vida_bayes.report.templates').joinpath('index.html.j2').is_file()
from vida_bayes.cli import main
assert main(['card', 'list']) == 0
print('MODELS', ' '.join(models))
print('SCENES', ' '.join(sorted(SCENES)))
"""


@pytest.mark.slow
def test_wheel_outside_the_checkout_loads_every_card_and_scene(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "vida_bayes", src / "vida_bayes", ignore=ignore)
    shutil.copytree(ROOT / "models", src / "models", ignore=ignore)
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", str(src), "-w", str(wheels)], check=True, capture_output=True)
    (wheel,) = wheels.glob("vida_bayes-*.whl")
    target = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)], check=True,
                   capture_output=True)
    assert (next(target.glob("vida_bayes-*.dist-info")) / "licenses" / "LICENSE").is_file()
    # -S: no site-packages .pth files, so no editable finder; the third-party packages by PYTHONPATH, after the wheel
    purelib = sysconfig.get_paths()["purelib"]
    env = {"PYTHONPATH": f"{target}:{purelib}", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
           "XDG_CACHE_HOME": str(tmp_path / "cache"), "MPLCONFIGDIR": str(tmp_path / "mpl")}
    res = subprocess.run([sys.executable, "-S", "-c", CHECK, str(target)], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = dict(line.split(" ", 1) for line in res.stdout.splitlines() if line.startswith(("MODELS", "SCENES")))
    assert out["MODELS"].split() == sorted(p.stem for p in (ROOT / "models").glob("*.toml"))
    assert out["SCENES"].split() == sorted(p.stem for p in (ROOT / "models" / "scenes").glob("*.toml"))
