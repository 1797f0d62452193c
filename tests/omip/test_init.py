"""The package's own version: the installed distribution's, or ``0+unknown`` in a source tree
that was never installed (run in a subprocess: the import's own code)."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata

import omip

_NOT_INSTALLED = """
from importlib import metadata
def version(name):
    raise metadata.PackageNotFoundError(name)
metadata.version = version
import omip
print(omip.__version__)
"""


def test_the_version_is_the_installed_distributions():
    assert omip.__version__ == metadata.version("omip")


def test_a_source_tree_never_installed_says_so():
    out = subprocess.run([sys.executable, "-c", _NOT_INSTALLED], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "0+unknown"
