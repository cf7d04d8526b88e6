"""`need(module, package)`: import a module, installing its PyPI package first when it is
missing (the scripts' only Python dependencies: numpy, Pillow, opencv-python-headless)."""
import importlib
import subprocess
import sys


def need(module, package):
    try:
        return importlib.import_module(module)
    except ImportError:
        print(f"installing {package} …", file=sys.stderr)
        subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", package])
        return importlib.import_module(module)
