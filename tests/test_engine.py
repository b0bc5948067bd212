"""The engine package: light import, leaf protocol, and the PSD ellipsoid (elliptic cylinder)."""

import subprocess
import sys


def test_import_proxreg_does_not_import_heavy_modules():
    code = ("import sys, proxreg; heavy = [m for m in ('cvxpy', 'scipy.sparse', 'clarabel', "
            "'osqp', 'pyscipopt') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", out.stdout
