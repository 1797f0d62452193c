"""The C library as a firmware build takes it: the public header alone, ``make lib`` and
``make check``, a C++ build, every array port documented, the version and hash macros."""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from derive.codegen import spec as SP
from derive.codegen.c_library import STRICT_CFLAGS
from derive.codegen.spec import defaults
from derive.model.robot import paper

HERE = Path(__file__).resolve().parent


@pytest.fixture
def cdir(root, tmp_path):
    """A copy of generated/c (make writes its objects there)."""
    dst = tmp_path / "c"
    shutil.copytree(root / "generated" / "c", dst)
    return dst


def _make(cdir: Path, *targets: str, cflags: str | None = None):
    args = ["make", "-s", "-C", str(cdir), *targets]
    if cflags is not None:
        args.append(f"CFLAGS={cflags}")
    return subprocess.run(args, capture_output=True, text=True, check=False)


@pytest.mark.parametrize("extra", ["", "-DOMIP_SINGLE"], ids=["double", "single"])
def test_make_lib_and_check_pass_under_the_strict_flags(cdir, extra):
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    flags = " ".join([*STRICT_CFLAGS, "-O2", extra]).strip()
    res = _make(cdir, "lib", "check", cflags=flags)
    assert res.returncode == 0, res.stdout + res.stderr
    assert (cdir / "libomip.a").is_file()
    assert "control_step: 16 rows, ok" in res.stdout
    assert "motor_command: 16 rows, ok" in res.stdout
    assert "FAILED" not in res.stdout


def test_make_check_fails_on_a_wrong_controller(cdir):
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    src = cdir / "omip_controller.c"
    text = src.read_text()
    src.write_text(text.replace("N_z *= s;", "N_z *= s * OMIP_R(1.01);"))
    assert _make(cdir, "check").returncode != 0  # a saturated row's moment is off by 1 %
    src.write_text(text.replace("state->psi, state->psidot, reference->psi_r",
                                "state->psi, OMIP_R(0.0), reference->psi_r"))
    res = _make(cdir, "clean", "check")
    assert res.returncode != 0
    assert "control_step" in res.stdout


def test_the_public_header_alone_writes_a_control_loop(cdir, tmp_path):
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    assert _make(cdir, "lib").returncode == 0
    exe = tmp_path / "loop"
    res = subprocess.run(["gcc", *STRICT_CFLAGS, "-O2", "-I", str(cdir),
                          str(HERE / "c" / "user_loop.c"), str(cdir / "libomip.a"), "-lm",
                          "-o", str(exe)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout
    assert run.stdout.startswith("viet2012 ")


def test_the_public_header_compiles_as_cpp(cdir, tmp_path):
    if shutil.which("g++") is None:
        pytest.skip("g++ is not installed: the C++ build of the public header is not checked")
    src = tmp_path / "api.cpp"
    src.write_text('#include "omip.h"\n#include "omip_model.h"\n'
                   "int main() { omip_params p = OMIP_ROBOT_DEFAULTS; omip_state s = {};\n"
                   "  omip_reference r = {}; omip_command c;\n"
                   "  return omip_control_step(&p, &s, &r, 0.01, &c) & ~OMIP_FAULT_PROJECTED; }\n")
    res = subprocess.run(["g++", "-std=c++11", "-pedantic", "-Wall", "-Wextra", "-Werror",
                          "-I", str(cdir), "-c", str(src), "-o", str(tmp_path / "api.o")],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr


def test_the_public_header_has_only_the_api(root):
    header = (root / "generated" / "c" / "omip.h").read_text()
    for internal in ("sin_kernel", "OMIP_SIN(", "OMIP_SQRT(", "<math.h>", "omip_dynamics(",
                     "omip_finite"):
        assert internal not in header, internal
    for api in ("int omip_control_step(", "int omip_motor_duty(", "OMIP_ROBOT_DEFAULTS",
                'extern "C"', "#define OMIP_N_WHEELS 3", "OMIP_FAULT_SATURATED"):
        assert api in header, api


def test_version_hash_and_defaults_macros(root):
    cdir = root / "generated" / "c"
    header = (cdir / "omip.h").read_text()
    version = tomllib.loads((root / "pyproject.toml").read_text())["project"]["version"]
    assert f'#define OMIP_VERSION "{version}"' in header
    digest = hashlib.sha256((cdir / "omip_model.c").read_bytes()).hexdigest()
    assert f'#define OMIP_MODEL_SHA256 "{digest}"' in header
    macro = re.search(r"#define OMIP_ROBOT_DEFAULTS (\{.*?\})", header, flags=re.S).group(1)
    values = [float(v) for v in re.findall(r"OMIP_R\(([^)]*)\)", macro)]
    assert values == list(defaults(paper()).values())


def test_every_array_port_is_documented_in_the_model_header(root):
    text = (root / "generated" / "c" / "omip_model.h").read_text()
    found = re.findall(r"/\* ((?:(?!\*/).)*)\*/\n\w+ (omip_\w+)\(", text, flags=re.S)
    blocks = {name: doc for doc, name in found}
    assert len(blocks) >= 12
    for spec in SP.specs(paper()):
        c_name = spec.name if spec.name.startswith("omip_") else f"omip_{spec.name}"
        if c_name not in blocks:
            continue  # linearizations: CasADi only
        doc = blocks[c_name]
        for port in (*spec.inputs, *spec.outputs):
            size = port.shape[0] * port.shape[1]
            if size > 1:
                assert f"{port.name}[{size}]:" in doc, (c_name, port.name)
                for unit in port.units:
                    assert f"{unit}" in doc, (c_name, port.name, unit)
