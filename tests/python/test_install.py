"""cmake --install puts the package into the prefix's site-packages, and it works from there."""
import os
import shutil
import subprocess

import pytest

from conftest import BUILD_DIR

SCRIPT = """
import diffusolve, sys
prefix = sys.argv[1]
assert diffusolve.__file__.startswith(prefix), diffusolve.__file__
t = diffusolve.Task("two_car")
assert t.path == prefix + "/plugins/libtwo_car.so", t.path
d = diffusolve.open_dataset("two_car/train.h5")
assert d.path.startswith(prefix + "/share/diffusolve/data/"), d.path
r = diffusolve.solve(t, d.x[0], d.y[0], "slsqp")
assert r.feasible, r
print("ok", diffusolve.version())
"""


def test_installed_package_imports_and_finds_its_plugins_and_data(tmp_path):
    cmake = shutil.which("cmake")
    if cmake is None:
        pytest.fail("cmake not found")
    prefix = tmp_path / "prefix"
    subprocess.run([cmake, "--install", str(BUILD_DIR), "--prefix", str(prefix)], check=True,
                   stdout=subprocess.DEVNULL)
    site = [p for p in prefix.glob("lib/python3*/*-packages") if (p / "diffusolve").is_dir()]
    assert len(site) == 1, list(prefix.glob("lib/python3*/*"))
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "DIFFUSOLVE_PLUGIN_PATH", "DIFFUSOLVE_DATA_PATH")}
    env["PYTHONPATH"] = str(site[0])
    out = subprocess.run(["/usr/bin/python3", "-c", SCRIPT, str(prefix)], env=env, cwd=tmp_path,
                         check=True, capture_output=True, text=True)
    assert out.stdout.startswith("ok ")
