"""ctest entry: runs the pytest suite of the binding from the source tree with the interpreter that
runs this script (ctest uses /usr/bin/python3). Exit code 77 = skipped (pytest or numpy missing)."""
import pathlib
import sys

here = pathlib.Path(__file__).resolve().parent
try:
    import numpy  # noqa: F401
    import pytest
except ImportError as e:
    print(f"SKIP: {e} (Debian: apt-get install python3-pytest python3-numpy)")
    sys.exit(77)
sys.path.insert(0, str(here.parent))
sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", str(here)] + sys.argv[1:]))
