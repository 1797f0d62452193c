"""The runtime reads only generated/, checks hashes, and never imports sympy."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from omip.core import artifacts


@pytest.fixture(autouse=True)
def fresh_cache():
    artifacts.manifest.cache_clear()
    artifacts.function.cache_clear()
    yield
    artifacts.manifest.cache_clear()
    artifacts.function.cache_clear()


def test_runtime_never_imports_sympy(root):
    code = ("import sys\n"
            "import omip.cli, omip.studies.reproduction, omip.model.iosys, omip.run.experiment\n"
            "omip.studies.reproduction.reproduce(None, duration=0.5, experiment=True)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'derive'))\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True)


def test_a_tampered_function_file_is_refused(root, tmp_path, monkeypatch):
    copy = tmp_path / "generated"
    shutil.copytree(root / "generated", copy)
    path = copy / "casadi" / "wheel_forces.casadi"
    path.write_bytes(path.read_bytes() + b"\n")
    monkeypatch.setenv("OMIP_GENERATED", str(copy))
    with pytest.raises(artifacts.ArtifactError, match="does not match its manifest hash"):
        artifacts.function("wheel_forces")
    assert artifacts.function("backstepping").name() == "backstepping"


def test_missing_artifacts_say_how_to_regenerate(tmp_path, monkeypatch):
    monkeypatch.setenv("OMIP_GENERATED", str(tmp_path))
    with pytest.raises(artifacts.ArtifactError, match=r"python3 dev\.py generate"):
        artifacts.manifest()


def test_unknown_function_lists_the_known_ones():
    with pytest.raises(artifacts.ArtifactError, match="known: backstepping"):
        artifacts.function("lqr")


@pytest.mark.parametrize("part", ["", "casadi", "manifest.json"])
def test_omip_generated_is_held_to_the_trust_rule_of_use(root, tmp_path, monkeypatch, part):
    """A tree named by $OMIP_GENERATED that others can write is refused, as through use()
    and --generated (it was read without the check)."""
    copy = tmp_path / "generated"
    shutil.copytree(root / "generated", copy)
    target = copy / part if part else copy
    target.chmod(target.stat().st_mode | 0o020)  # group-writable
    monkeypatch.setenv("OMIP_GENERATED", str(copy))
    with pytest.raises(artifacts.ArtifactError, match="refusing the generated tree"):
        artifacts.generated_dir()
    with pytest.raises(artifacts.ArtifactError, match="refusing the generated tree"):
        artifacts.use(copy)


def test_a_tree_from_before_the_designs_asks_to_be_regenerated(root, tmp_path):
    """A tree written before the manifest carried the LQR and outer-loop designs (its digest
    right): one clear error, not a KeyError."""
    import hashlib  # noqa: PLC0415
    import json  # noqa: PLC0415

    from omip.model.designs import OuterLoop  # noqa: PLC0415

    copy = tmp_path / "generated"
    shutil.copytree(root / "generated", copy)
    data = json.loads((copy / "manifest.json").read_text())
    del data["designs"]
    text = json.dumps(data, indent=2, sort_keys=True) + "\n"
    (copy / "manifest.json").write_text(text)
    digest = (copy / artifacts.DIGEST).read_text().splitlines()
    digest[-1] = digest[-1].replace(digest[-1].split()[0],
                                    hashlib.sha256(text.encode()).hexdigest())
    (copy / artifacts.DIGEST).write_text("\n".join(digest) + "\n")
    artifacts.use(copy)
    try:
        with pytest.raises(artifacts.ArtifactError,
                           match=r"has no designs \(it predates them\); regenerate"):
            OuterLoop()
    finally:
        artifacts.use(None)
