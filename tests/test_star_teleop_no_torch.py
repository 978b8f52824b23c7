"""star_teleop (data collection) never imports PyTorch: every module imports with torch made
unimportable, and nothing pulls torch in indirectly."""
import subprocess
import sys


def test_every_star_teleop_module_imports_without_torch():
    code = (
        "import importlib, pkgutil, sys\n"
        "sys.modules['torch'] = None  # any 'import torch' now raises ImportError\n"
        "import star_teleop\n"
        "names = [m.name for m in pkgutil.walk_packages(star_teleop.__path__, 'star_teleop.')]\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        "loaded = [m for m in sys.modules if m == 'torch' or m.startswith('torch.')]\n"
        "assert sys.modules['torch'] is None and not loaded[1:], loaded\n"
        "print(len(names))\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert int(run.stdout.split()[-1]) >= 10
