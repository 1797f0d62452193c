"""Mutation testing by a tool: cosmic-ray's operators on a seeded sample. Prints and writes only.

Run: ``python3 dev.py mutate [--sample 300] [--seed 20261224] [--jobs 2] [--at COMMIT]
[--out build/mutation] [--sample-from RESULTS]`` (which installs the ``mutation`` extra:
cosmic-ray and pytest-cov), or this script with those installed. Hours, not minutes;
resumable: a second call with the same commit, sample and seed runs only the mutants without
a result.

What it does, in a clean clone of the checkout's ``HEAD`` (``OUT/tree-J``, one per job; the
mutants are written to disk there, never here):

1. **Which tests run which line**: the whole suite once under coverage with one context per
   test (pytest-cov's ``--cov-context=test``) and its durations (JUnit XML).
2. **Every mutant the tool defines** over ``omip/`` and ``derive/``: each occurrence of each of
   cosmic-ray's core operators (arithmetic, comparison, unary and boolean operators, ``and`` /
   ``or``, ``True`` / ``False``, numbers +-1, ``break`` / ``continue``, exception types,
   removed decorators, loops run zero times), and one operator the tool does not have, a call
   statement removed (``f(x)`` on its own line becomes ``None``). cosmic-ray's two random
   operators (``VariableReplacer``, ``VariableInserter``) are left out: a mutant must be the
   same every time.
3. **A seeded sample** of ``--sample`` of them spread over every module: each module with
   mutants gets at least two, the rest in proportion to its mutants, drawn by
   ``random.Random(seed)``.
4. **Each mutant against the tests that run its lines**, fastest first, stopping at the
   first failure (``pytest -x``). Where coverage saw no test run them (code run only at
   import, or only in the tests' subprocesses), the module's mirrored tests
   (``tests/<package>/.../test_<module>*.py``). For every mutant of ``derive/`` also the
   regeneration test (``tests/derive/test_generated.py``, last), which regenerates the tree in
   a subprocess, where coverage cannot attribute the generator's lines to it, and fails on
   any changed byte. Outcomes: ``killed`` (a test failed or the module no longer imports),
   ``survived`` (every selected test passed), ``uncovered`` (no test selected at all: counted
   as survived), ``timeout`` (over ``--timeout`` seconds: reported apart, not counted as
   killed). Each result records which selection ran.

A mutant shown equivalent is not run: one inside an annotation of a module that defers its
annotations (``from __future__ import annotations``: never evaluated), or one listed in
``bench/mutation_equivalent.toml`` with the reason no input tells it from the original
(matched by module, operator and the changed line's text). Outcome ``equivalent``, with the
reason; not scored.

``--sample-from RESULTS`` runs the mutants of an earlier run's results file again instead of
drawing a sample: each is found in the tree by its module, operator and changed lines (the
nearest to its old line if several match). One whose code is gone is reported ``gone`` and
replaced by one drawn from the same module's mutants now (seeded by the gone mutant).

Last, every test that killed a mutant runs on the unmutated tree: a kill by a test that fails
there anyway counts as ``error``, not as a kill.

Results: ``OUT/results.jsonl`` (one line per mutant, with its diff) and ``OUT/report.md``
(the score per module and overall, and every survivor's diff). The score is
``killed / (killed + survived + uncovered)``.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("omip", "derive")
RANDOM_OPERATORS = {"core/VariableReplacer", "core/VariableInserter"}
REMOVE_CALL = "omip/RemoveCallStatement"
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.toml")
"""The mutants shown equivalent, each with its reason (matched by module, operator and the
changed line's text, so they hold across commits)."""
REGENERATION = "tests/derive/test_generated.py"
"""Regenerates the tree in a subprocess and compares every byte: selected for every mutant of
``derive/``, whose code coverage cannot attribute to it."""


def _remove_call_operator():
    """A call on a line of its own replaced by ``None`` (cosmic-ray has no removed call)."""
    import parso  # noqa: PLC0415
    from cosmic_ray.operators.operator import Example, Operator  # noqa: PLC0415

    class RemoveCallStatement(Operator):
        def mutation_positions(self, node):
            if (node.type == "atom_expr" and node.parent is not None
                    and node.parent.type == "simple_stmt"
                    and node.children[-1].type == "trailer"
                    and node.children[-1].children[0].value == "("):
                yield (node.start_pos, node.end_pos)

        def mutate(self, node, index):
            assert index == 0
            none = parso.parse("None").children[0]
            none.prefix = node.get_first_leaf().prefix  # the line's indentation
            return none

        @classmethod
        def examples(cls):
            return (Example("f(x)\n", "None\n"),)

    return RemoveCallStatement()


def _operators() -> dict:
    from cosmic_ray import plugins  # noqa: PLC0415

    ops = {name: plugins.get_operator(name)() for name in sorted(plugins.operator_names())
           if name not in RANDOM_OPERATORS and not plugins.get_operator(name).arguments()}
    ops[REMOVE_CALL] = _remove_call_operator()
    return ops


def _modules(tree: Path) -> list[Path]:
    return sorted(p.relative_to(tree) for pkg in PACKAGES for p in (tree / pkg).rglob("*.py"))


def enumerate_mutants(tree: Path, ops: dict) -> list[dict]:
    """Every (module, operator, occurrence) with the lines it changes."""
    from cosmic_ray.ast import ast_nodes, get_ast_from_path  # noqa: PLC0415

    out = []
    for module in _modules(tree):
        ast = get_ast_from_path(tree / module)
        for name, op in ops.items():
            positions = ((s, e) for node in ast_nodes(ast) for s, e in op.mutation_positions(node))
            for occurrence, (start, end) in enumerate(positions):
                out.append({"module": str(module), "operator": name, "occurrence": occurrence,
                            "lines": [start[0], end[0]]})
    return out


def sample(mutants: list[dict], size: int, seed: int) -> list[dict]:
    """At least two per module, the rest in proportion, seeded."""
    rng = random.Random(seed)
    by_module = defaultdict(list)
    for m in mutants:
        by_module[m["module"]].append(m)
    total = len(mutants)
    quota = {mod: min(len(ms), max(2, round(size * len(ms) / total)))
             for mod, ms in sorted(by_module.items())}
    picked = []
    for mod, ms in sorted(by_module.items()):
        picked += rng.sample(ms, quota[mod])
    rest = [m for m in mutants if m not in picked]
    if len(picked) < size:
        picked += rng.sample(rest, min(size - len(picked), len(rest)))
    return sorted(picked, key=lambda m: (m["module"], m["operator"], m["occurrence"]))


def _changed(diff: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The removed and the added lines of a unified diff, stripped."""
    body = [ln for ln in diff.splitlines() if not ln.startswith(("---", "+++", "@@"))]
    return (tuple(ln[1:].strip() for ln in body if ln.startswith("-")),
            tuple(ln[1:].strip() for ln in body if ln.startswith("+")))


def _diff(module: str, before: str, after: str) -> str:
    return "".join(difflib.unified_diff(before.splitlines(True), after.splitlines(True),
                                        module, module, n=1))


def _in_annotation(before: str, after: str) -> bool:
    """Whether the first changed character lies in an annotation of a module that defers them
    (``from __future__ import annotations``: an annotation is then never evaluated)."""
    tree = ast.parse(before)
    if not any(isinstance(n, ast.ImportFrom) and n.module == "__future__"
               and any(a.name == "annotations" for a in n.names) for n in tree.body):
        return False
    at = next((i for i, (a, b) in enumerate(zip(before, after, strict=False)) if a != b),
              min(len(before), len(after)))
    line = before.count("\n", 0, at) + 1
    col = at - (before.rfind("\n", 0, at) + 1)
    spans = []
    for node in ast.walk(tree):
        notes = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            notes.append(node.returns)
        if isinstance(node, ast.arg | ast.AnnAssign):
            notes.append(node.annotation)
        spans += [(a.lineno, a.col_offset, a.end_lineno, a.end_col_offset) for a in notes if a]
    return any((l0, c0) <= (line, col) < (l1, c1) for l0, c0, l1, c1 in spans)


def equivalents() -> list[dict]:
    """The curated equivalent mutants (:data:`EQUIVALENT`)."""
    return tomllib.loads(EQUIVALENT.read_text())["equivalent"]


def equivalent_reason(m: dict, before: str, after: str, diff: str,
                      known: list[dict]) -> str | None:
    """Why the mutant ``m`` (``before`` -> ``after``, their ``diff``) is equivalent, or None."""
    if _in_annotation(before, after):
        return "an annotation, never evaluated (the module defers annotations)"
    removed, added = _changed(diff)
    for e in known:
        if (e["module"] == m["module"] and e["operator"] == m["operator"]
                and e["removed"].strip() in removed and e["added"].strip() in added):
            return e["reason"]
    return None


def relocate(previous: list[dict], tree: Path, mutants: list[dict], ops: dict) -> list[dict]:
    """The mutants of an earlier run's results, found again in ``tree``: same module and
    operator, the same changed lines (the nearest to the old line when several match). A
    mutant whose code is gone is returned with ``"gone": True``."""
    from cosmic_ray.mutating import mutate_code  # noqa: PLC0415

    by_key = defaultdict(list)
    for m in mutants:
        by_key[m["module"], m["operator"]].append(m)
    code = {}
    out = []
    for r in previous:
        want = _changed(r["diff"])
        src = code.setdefault(r["module"], (tree / r["module"]).read_text())
        lines = src.splitlines()
        found = []
        for m in by_key.get((r["module"], r["operator"]), []):
            first = m["lines"][0]
            if not want[0] or lines[first - 1].strip() not in want[0]:
                continue
            after = mutate_code(src, ops[m["operator"]], m["occurrence"])
            if after is not None and _changed(_diff(m["module"], src, after)) == want:
                found.append(m)
        if found:
            out.append(min(found, key=lambda m: abs(m["lines"][0] - r["lines"][0])))
        else:
            out.append({"module": r["module"], "operator": r["operator"], "lines": r["lines"],
                        "occurrence": f"gone {r['occurrence']}",  # no key of a mutant now
                        "was": r["occurrence"], "gone": True, "diff": r["diff"]})
    return out + _replacements(out, mutants)


def _replacements(chosen: list[dict], mutants: list[dict]) -> list[dict]:
    """For each mutant whose code is gone, one drawn from the same module's mutants now (seeded
    by the module and the gone mutant, so the same on every call), that the module keeps its
    share of the sample."""
    taken = {(m["module"], m["operator"], m["occurrence"]) for m in chosen}
    out = []
    for g in (m for m in chosen if m.get("gone")):
        pool = [m for m in mutants if m["module"] == g["module"]
                and (m["module"], m["operator"], m["occurrence"]) not in taken]
        if pool:
            rng = random.Random(f"{g['module']}:{g['operator']}:{g['was']}")
            pick = rng.choice(pool)
            taken.add((pick["module"], pick["operator"], pick["occurrence"]))
            out.append({**pick, "replaces": f"{g['operator']} #{g['was']}"})
    return out


def _clone(dest: Path, commit: str) -> None:
    if dest.exists():
        shutil.rmtree(dest)
    subprocess.run(["git", "clone", "-q", "--no-checkout", str(ROOT), str(dest)], check=True)
    subprocess.run(["git", "checkout", "-q", commit], cwd=dest, check=True)


def _env(tree: Path) -> dict:
    return {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}


def coverage_map(tree: Path, out: Path, jobs: int) -> tuple[dict, dict]:
    """``{module: {line: [test ids]}}`` and ``{test id: seconds}`` from one covered suite run."""
    cov, junit = out / "coverage.sqlite", out / "junit.xml"
    if not (cov.exists() and junit.exists()):
        print("mutation: the suite under coverage, one context per test", flush=True)
        subprocess.call([sys.executable, "-m", "pytest", "-q", "-n", str(jobs),
                         "-p", "no:cacheprovider", *[f"--cov={p}" for p in PACKAGES],
                         "--cov-context=test", "--cov-report=", f"--junitxml={junit}"],
                        cwd=tree, env={**_env(tree), "COVERAGE_FILE": str(cov)})
    import coverage  # noqa: PLC0415

    data = coverage.CoverageData(basename=str(cov))
    data.read()
    lines: dict = {}
    for path in data.measured_files():
        rel = Path(path).resolve().relative_to(tree.resolve()) if path.startswith(str(tree)) \
            else None
        if rel is None:
            continue
        per_line = defaultdict(set)
        for line, contexts in data.contexts_by_lineno(path).items():
            for c in contexts:
                if c:
                    per_line[line].add(c.split("|")[0])
        lines[str(rel)] = per_line
    durations = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        cls, name = case.get("classname", ""), case.get("name", "")
        parts = cls.split(".")
        file = "/".join(parts[:-1] if parts[-1][:1].isupper() else parts) + ".py"
        klass = parts[-1] + "::" if parts[-1][:1].isupper() else ""
        durations[f"{file}::{klass}{name}"] = float(case.get("time", 0) or 0)
    return lines, durations


def _tests_for(m: dict, lines: dict, durations: dict, tree: Path) -> tuple[list[str], str]:
    """The tests to run for ``m``, fastest first, and how they were chosen."""
    per_line = lines.get(m["module"], {})
    tests = set()
    for line in range(m["lines"][0], m["lines"][1] + 1):
        tests |= per_line.get(line, set())
    how = "coverage"
    module = Path(m["module"])
    if not tests:
        folder = tree / "tests" / module.parent
        stem = module.stem.strip("_")  # __init__, __main__: test_init.py, test_main.py
        tests = {str(p.relative_to(tree)) for p in sorted(folder.glob(f"test_{stem}*.py"))}
        how = "fallback"
    if module.parts[0] == "derive":  # the generator also runs in the tests' subprocesses
        tests.add(REGENERATION)
        how += "+regeneration"

    def cost(t: str) -> tuple[float, str]:
        if "::" in t:
            return durations.get(t, 1.0), t
        return sum(d for k, d in durations.items() if k.startswith(t + "::")), t

    return sorted(tests, key=cost), how


def run_mutant(tree: Path, m: dict, ops: dict, chosen: tuple[list[str], str],
               timeout: float, known: list[dict]) -> dict:
    """Apply one mutant in ``tree``, run its tests, put the module back."""
    from cosmic_ray.mutating import use_mutation  # noqa: PLC0415

    if m.get("gone"):
        return {**m, "outcome": "gone", "tests": 0, "selection": "", "seconds": 0.0,
                "detail": "the code it changed is no longer there"}
    path = tree / m["module"]
    tests, how = chosen
    start = time.perf_counter()
    with use_mutation(path, ops[m["operator"]], m["occurrence"]) as (before, after):
        diff = _diff(m["module"], before, after or "")
        reason = None if after is None else equivalent_reason(m, before, after, diff, known)
        if after is None:
            outcome, detail = "not-applied", ""
        elif reason:
            outcome, detail = "equivalent", reason
        elif not tests:
            outcome, detail = "uncovered", ""
        else:
            args = tree / ".mutation-tests"
            args.write_text("\n".join(tests) + "\n")
            try:
                proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-n0",
                                       "-p", "no:cacheprovider", f"@{args}"], cwd=tree,
                                      env=_env(tree), capture_output=True, text=True,
                                      timeout=timeout, check=False)
                outcome = "survived" if proc.returncode == 0 else "killed"
                if proc.returncode == 5:
                    outcome = "error"  # no test collected: the map is stale
                failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, re.M)
                last = proc.stdout.strip().splitlines() or [""]
                detail = failed[0] if failed else last[-1]
            except subprocess.TimeoutExpired:
                outcome, detail = "timeout", f"over {timeout:g} s"
    subprocess.run(["git", "checkout", "-q", "--", "."], cwd=tree, check=True)
    return {**m, "outcome": outcome, "tests": len(tests), "selection": how, "detail": detail,
            "seconds": round(time.perf_counter() - start, 1), "diff": diff}


def _baseline(tree: Path, results: list[dict], jobs: int) -> None:
    """Every test that killed a mutant, run on the unmutated tree: a kill by a test that fails
    there anyway is no kill (its mutants become ``error``)."""
    killers = sorted({r["detail"].split("[")[0] for r in results
                      if r["outcome"] == "killed" and "::" in r["detail"]})
    if not killers:
        return
    args = tree / ".mutation-tests"
    args.write_text("\n".join(killers) + "\n")
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", str(jobs), "-p",
                           "no:cacheprovider", "-rf", f"@{args}"], cwd=tree, env=_env(tree),
                          capture_output=True, text=True, check=False)
    failing = {f.split("[")[0] for f in re.findall(r"^FAILED (\S+)", proc.stdout, re.M)}
    print(f"mutation: baseline: the {len(killers)} killing tests on the unmutated tree: "
          f"{'all pass' if proc.returncode == 0 else f'{len(failing)} fail'}"
          + "".join(f"\n  fails unmutated: {t}" for t in sorted(failing)), flush=True)
    for r in results:
        if r["outcome"] == "killed" and r["detail"].split("[")[0] in failing:
            r["outcome"], r["detail"] = "error", f"its killing test fails unmutated: {r['detail']}"


def report(results: list[dict], out: Path, head: str, what: str) -> str:
    """``OUT/report.md``: the score per module and overall, every survivor's diff, every
    equivalent mutant's reason; returns the summary line."""
    per = defaultdict(lambda: defaultdict(int))
    for r in results:
        per[r["module"]][r["outcome"]] += 1

    def score(c):
        n = c["killed"] + c["survived"] + c["uncovered"]
        return c["killed"] / n if n else float("nan")

    total = defaultdict(int)
    for c in per.values():
        for k, v in c.items():
            total[k] += v
    lines = ["# Mutation testing: cosmic-ray on a seeded sample", "",
             (f"Commit {head}, {what}, {len(results)} mutants. Score = killed / (killed + "
              "survived + uncovered); equivalent mutants (below, each with its reason), "
              "timeouts, mutants whose code is gone and errors (a kill by a test that fails "
              "unmutated) are not scored."), "",
             ("| module | mutants | killed | survived | uncovered | equivalent | timeout | error | "
              "score |"), "|---|---|---|---|---|---|---|---|---|"]
    for mod, c in sorted(per.items()):
        lines.append(f"| {mod} | {sum(c.values())} | {c['killed']} | {c['survived']} | "
                     f"{c['uncovered']} | {c['equivalent']} | {c['timeout']} | {c['error']} | "
                     f"{score(c):.0%} |")
    lines.append(f"| **all** | {sum(total.values())} | {total['killed']} | {total['survived']} "
                 f"| {total['uncovered']} | {total['equivalent']} | {total['timeout']} | "
                 f"{total['error']} | {score(total):.1%} |")
    for title, kinds in (("Survivors", ("survived", "uncovered")), ("Equivalent", ("equivalent",)),
                         ("Timeouts, gone and errors", ("timeout", "gone", "error"))):
        lines += ["", f"## {title}", ""]
        for r in results:
            if r["outcome"] in kinds:
                lines += [(f"### {r['module']}:{r['lines'][0]} {r['operator']} #{r['occurrence']} "
                           f"({r['outcome']}, {r.get('tests', 0)} tests)"), ""]
                if r["outcome"] not in ("survived", "uncovered"):
                    lines += [r.get("detail", ""), ""]
                lines += ["```diff", r["diff"].rstrip(), "```", ""]
    text = "\n".join(lines) + "\n"
    (out / "report.md").write_text(text)
    scored = total["killed"] + total["survived"] + total["uncovered"]
    low = sorted(m for m, c in per.items() if score(c) < 0.7)
    return (f"{total['killed']} of {scored} killed ({score(total):.1%}), {total['equivalent']} "
            f"equivalent, {total['timeout']} timeouts, {total['gone']} gone, {total['error']} "
            f"errors; modules under 70 %: {', '.join(low) or 'none'}")


def _choose(a: argparse.Namespace, tree: Path, ops: dict, out: Path) -> tuple[list, str, Path]:
    """The mutants to run (a seeded sample, or an earlier run's found again), what they are,
    and the results file."""
    mutants = enumerate_mutants(tree, ops)
    modules = len({m["module"] for m in mutants})
    if a.sample_from:
        rows = [json.loads(row) for row in a.sample_from.read_text().splitlines()]
        previous = list({(r["module"], r["operator"], r["occurrence"]): r  # a resumed run's last
                         for r in rows}.values())
        chosen = relocate(previous, tree, mutants, ops)
        what = f"the mutants of {a.sample_from.parent.name}/{a.sample_from.name}"
        results = out / f"results-from-{a.sample_from.parent.name}-{a.sample_from.stem}.jsonl"
    else:
        chosen = sample(mutants, a.sample, a.seed)
        what = f"seed {a.seed}, sample {a.sample}"
        results = out / f"results-{a.seed}-{a.sample}.jsonl"
    print(f"mutation: {len(mutants)} mutants over {modules} modules; {len(chosen)} to run "
          f"({what})", flush=True)
    return chosen, what, results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=300)
    ap.add_argument("--seed", type=int, default=20261224)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--at", default="HEAD", help="the commit to mutate (default HEAD)")
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "mutation")
    ap.add_argument("--list", action="store_true", help="print the sample and stop")
    ap.add_argument("--sample-from", type=Path, metavar="RESULTS",
                    help="run the mutants of an earlier run's results file again (found by "
                    "their changed lines) instead of drawing a sample")
    a = ap.parse_args(argv)
    head = subprocess.run(["git", "rev-parse", "--short", a.at], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    out = a.out / head
    out.mkdir(parents=True, exist_ok=True)
    trees = [out / f"tree-{j}" for j in range(a.jobs)]
    for t in trees:
        if not (t / ".git").exists():
            _clone(t, head)
        subprocess.run(["git", "checkout", "-q", "--", "."], cwd=t, check=True)  # a killed run
    ops = _operators()
    chosen, what, results_file = _choose(a, trees[0], ops, out)
    if a.list:
        for m in chosen:
            print(m["module"], m["lines"][0], m["operator"], m["occurrence"],
                  "gone" if m.get("gone") else "")
        return 0
    lines, durations = coverage_map(trees[0], out, a.jobs)
    known = equivalents()
    done = {}
    if results_file.exists():
        for row in results_file.read_text().splitlines():
            r = json.loads(row)
            stale = (r["outcome"] in ("survived", "uncovered")
                     and not r.get("selection", "").endswith("regeneration")
                     and r["module"].startswith("derive/"))  # run before the selection had it
            if not stale and (r["outcome"] != "uncovered" or "selection" in r):
                done[r["module"], r["operator"], r["occurrence"]] = r
    todo = [m for m in chosen if (m["module"], m["operator"], m["occurrence"]) not in done]
    free = list(trees)

    def one(m: dict) -> dict:
        tree = free.pop()
        try:
            return run_mutant(tree, m, ops, _tests_for(m, lines, durations, tree), a.timeout,
                              known)
        finally:
            free.append(tree)

    with ThreadPoolExecutor(a.jobs) as pool, results_file.open("a") as f:
        for r in pool.map(one, todo):
            f.write(json.dumps(r) + "\n")
            f.flush()
            done[r["module"], r["operator"], r["occurrence"]] = r
            print(f"[{len(done)}/{len(chosen)}] {r['outcome']:>9} {r['seconds']:>6.1f} s "
                  f"{r['module']}:{r['lines'][0]} {r['operator']}", flush=True)
    results = [done[m["module"], m["operator"], m["occurrence"]] for m in chosen]
    _baseline(trees[0], results, a.jobs)
    print("mutation:", report(results, out, head, what))
    return 0


if __name__ == "__main__":
    sys.exit(main())
