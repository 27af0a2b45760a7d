"""A plan (TOML) and the tasks it is: each one `glimpse` invocation with the files it reads,
the files it leaves, and the checks that say from those files whether it is done.

Paths are relative to the output directory, laid out as `benches/results/run.sh` writes it and
`glimpse report` reads it::

    ref/<scene>.exr                     a reference (combined from its parts, or a single part;
                                        `dir` other than ref for a second one of a scene)
    ref/parts/<scene>.s<seed>.exr       the parts of a reference of several seeds
    runs/<scene>/<method>/<method>.exr  a render run (+ .csv log, contact sheets, summary.txt);
                                        with several seeds runs/<scene>/<method>.s<seed>/
    pre/run<N>/<scene>.<method>.json    a preprocessing run's --stats-json (+ .exr, .csv, .txt)
    approx/<scene>/<approximation>.csv  a step-0 approximation's log (+ .exr, .txt)
    sweep/<scene>.k<K>.csv              `glimpse bench estimate --csv` (+ .md, its stdout)
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .checks import Check, Checks

DEFAULT_REFERENCE_SEED = 1_000_003  # `glimpse reference --seed` default


class PlanError(ValueError):
    """A plan that cannot be run as written (the message says where)."""


@dataclass(frozen=True)
class Task:
    key: str  # unique in the plan: the path of the file that says it is done
    kind: str  # part | reference | combine | run | pre | approx | sweep
    label: str  # for people: "reference part two-rooms seed 1000004"
    scene: str
    argv: tuple[str, ...]  # glimpse's arguments (paths relative to the output directory)
    checks: Checks
    inputs: tuple[str, ...] = ()  # files it reads (relative), made by `deps` or already there
    deps: tuple[str, ...] = ()  # keys of the tasks that make its inputs
    stdout: str | None = None  # where its stdout is kept (relative), if anywhere
    stderr: str | None = None  # likewise stderr (else it is only kept on failure, as a tail)
    seed: int | None = None
    seeds: tuple[int, ...] = ()  # a combine: the parts' seeds, in order


@dataclass
class Plan:
    tasks: list[Task]
    report: dict | None = None  # [report]: title, flip, markdown
    source: str = ""

    def by_key(self) -> dict[str, Task]:
        return {t.key: t for t in self.tasks}


@dataclass
class _Reference:
    name: str
    scene: str
    path: str
    seeds: tuple[int, ...]
    resolution: str | None
    key: str


def _size(res: str | None, where: str) -> tuple[int, int] | None:
    if res is None:
        return None
    m = re.fullmatch(r"(\d+)x(\d+)", res)
    if not m:
        raise PlanError(f"{where}: resolution {res!r} is not WIDTHxHEIGHT")
    return int(m.group(1)), int(m.group(2))


def _list(entry: dict, key: str, where: str, default=None) -> list:
    v = entry.get(key, default)
    if v is None:
        raise PlanError(f"{where}: `{key}` is required")
    if not isinstance(v, list):
        v = [v]
    if not v:
        raise PlanError(f"{where}: `{key}` is empty")
    return v


def _args(entry: dict, where: str) -> list[str]:
    a = entry.get("args", [])
    if not isinstance(a, list) or not all(isinstance(x, str) for x in a):
        raise PlanError(f"{where}: `args` must be a list of strings (extra glimpse flags)")
    return list(a)


_KNOWN = {
    None: {"resolution", "reference", "runs", "preprocess", "approximation", "sweep", "report"},
    "reference": {"scene", "scenes", "name", "dir", "spp", "seeds", "parts", "first_seed", "resolution",
                  "light_particles", "args"},
    "runs": {"scenes", "methods", "seeds", "time", "reference", "resolution", "pt_spp", "args",
             "intermediates"},
    "preprocess": {"scenes", "methods", "repeats", "resolution", "args"},
    "approximation": {"scenes", "approximations", "method", "reference", "resolution", "args"},
    "sweep": {"scenes", "k", "overlaps", "reference", "resolution", "args"},
    "report": {"title", "flip", "markdown"},
}


def _unknown(entry: dict, kind: str | None, where: str) -> None:
    extra = set(entry) - _KNOWN[kind]
    if extra:
        raise PlanError(f"{where}: unknown key(s) {', '.join(sorted(extra))} "
                        f"(known: {', '.join(sorted(_KNOWN[kind]))})")


def load(path: Path | str) -> Plan:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise PlanError(f"{path}: not TOML: {e}") from e
    plan = parse(data)
    plan.source = str(path)
    return plan


def parse(data: dict) -> Plan:
    """The tasks of a plan (a parsed TOML document); raises PlanError for a bad plan: unknown
    keys, a seed repeated within one reference, two tasks writing one file, a run measured
    against a reference that holds its own seed, a missing reference name."""
    _unknown(data, None, "plan")
    resolutions = data.get("resolution", {})
    if not isinstance(resolutions, dict):
        raise PlanError("plan: `resolution` is a table scene = \"WxH\"")

    def res_of(entry: dict, scene: str, where: str) -> str | None:
        r = entry.get("resolution", resolutions.get(scene))
        _size(r, where)
        return r

    def res_args(r: str | None) -> list[str]:
        return ["--resolution", r] if r else []

    tasks: list[Task] = []
    refs: dict[str, _Reference] = {}

    for i, e in enumerate(data.get("reference", [])):
        where = f"reference #{i + 1}"
        _unknown(e, "reference", where)
        if "scene" in e and "scenes" in e:
            raise PlanError(f"{where}: give `scene` or `scenes`, not both")
        scenes = _list(e, "scenes", where, [e["scene"]] if "scene" in e else None)
        for scene in scenes:
            tasks.extend(_reference_tasks(e, scene, refs, res_of, res_args))

    def reference_of(e: dict, scene: str, where: str, seeds: list[int] | None = None):
        """The plan's reference an entry measures against: `reference = true` the one named
        after the scene, a string names one, false/absent none."""
        ref = e.get("reference", False)
        if ref is False:
            return None
        name = scene if ref is True else ref.format(scene=scene) if isinstance(ref, str) else ref
        if not isinstance(name, str) or name not in refs:
            raise PlanError(f"{where}: no reference {name!r} in the plan "
                            f"(it has {', '.join(refs) or 'none'})")
        rf = refs[name]
        if rf.scene != scene:
            raise PlanError(f"{where}: reference {name!r} is of {rf.scene}, not {scene}")
        if rf.resolution and res_of(e, scene, where) and rf.resolution != res_of(e, scene, where):
            raise PlanError(f"{where}: reference {name!r} is {rf.resolution}, "
                            f"the runs {res_of(e, scene, where)}")
        for s in seeds or []:
            if s in rf.seeds:
                raise PlanError(f"{where}: seed {s} is one of reference {name!r}'s seeds; a "
                                "reference must not share the seed of the runs it judges")
        return rf

    def ref_args(rf: _Reference | None) -> list[str]:
        return ["--reference", rf.path] if rf else []

    def ref_deps(rf: _Reference | None) -> tuple[str, ...]:
        return (rf.key,) if rf else ()

    for i, e in enumerate(data.get("runs", [])):
        where = f"runs #{i + 1}"
        _unknown(e, "runs", where)
        scenes = _list(e, "scenes", where)
        methods = _list(e, "methods", where)
        seeds = _list(e, "seeds", where, [0])
        if len(set(seeds)) != len(seeds):
            raise PlanError(f"{where}: a seed is listed twice")
        t = e.get("time")
        if not isinstance(t, (int, float)) or t <= 0:
            raise PlanError(f"{where}: `time` (seconds per run) must be a positive number")
        pt_spp = e.get("pt_spp", 1_048_576)
        for scene in scenes:
            r = res_of(e, scene, where)
            rf = reference_of(e, scene, where, seeds)
            for m in methods:
                for s in seeds:
                    mdir = m if len(seeds) == 1 else f"{m}.s{s}"
                    d = f"runs/{scene}/{mdir}"
                    exr = f"{d}/{m}.exr"
                    spp = ["--spp", str(pt_spp)] if m == "pt" else []
                    inter = [] if e.get("intermediates", True) else ["--no-intermediates"]
                    tasks.append(Task(
                        key=exr, kind="run", label=f"run {scene} {m} seed {s} ({t:g} s)",
                        scene=scene, seed=s,
                        argv=("render", scene, *res_args(r), "--method", m, *spp, "--time",
                              f"{t:g}", "--seed", str(s), *inter, *ref_args(rf), *_args(e, where),
                              "-o", exr),
                        checks=Checks((
                            Check("log", f"{d}/{m}.csv"),
                            Check("exr", exr, attrs=(("method", m), ("seed", str(s))),
                                  size=_size(r, where)),
                        )),
                        inputs=(rf.path,) if rf else (), deps=ref_deps(rf),
                        stderr=f"{d}/summary.txt"))

    for i, e in enumerate(data.get("preprocess", [])):
        where = f"preprocess #{i + 1}"
        _unknown(e, "preprocess", where)
        for rep in range(1, int(e.get("repeats", 3)) + 1):
            for scene in _list(e, "scenes", where):
                r = res_of(e, scene, where)
                for m in _list(e, "methods", where):
                    stem = f"pre/run{rep}/{scene}.{m}"
                    tasks.append(Task(
                        key=f"{stem}.json", kind="pre",
                        label=f"preprocessing {scene} {m} (run {rep})", scene=scene,
                        argv=("render", scene, *res_args(r), "--method", m, "--time", "0.001",
                              "--no-intermediates", *_args(e, where), "-o", f"{stem}.exr",
                              "--stats-json", f"{stem}.json"),
                        checks=Checks((Check("log", f"{stem}.csv"),
                                       Check("exr", f"{stem}.exr", attrs=(("method", m),)),
                                       Check("json", f"{stem}.json"))),
                        stderr=f"{stem}.txt"))

    for i, e in enumerate(data.get("approximation", [])):
        where = f"approximation #{i + 1}"
        _unknown(e, "approximation", where)
        m = e.get("method", "vc+ab")
        for scene in _list(e, "scenes", where):
            r = res_of(e, scene, where)
            rf = reference_of(e, scene, where, [0])
            for a in _list(e, "approximations", where, ["uniform", "photon", "lean"]):
                stem = f"approx/{scene}/{a}"
                tasks.append(Task(
                    key=f"{stem}.exr", kind="approx", label=f"approximation {scene} {a}",
                    scene=scene,
                    argv=("render", scene, *res_args(r), "--method", m, "--approximation", a,
                          "--time", "0.001", "-v", *ref_args(rf), *_args(e, where),
                          "-o", f"{stem}.exr"),
                    checks=Checks((Check("log", f"{stem}.csv"),
                                   Check("exr", f"{stem}.exr", attrs=(("method", m),)))),
                    inputs=(rf.path,) if rf else (), deps=ref_deps(rf), stderr=f"{stem}.txt"))

    for i, e in enumerate(data.get("sweep", [])):
        where = f"sweep #{i + 1}"
        _unknown(e, "sweep", where)
        overlaps = _list(e, "overlaps", where, [0.95, 0.85, 0.75, 0.6, 0.5])
        for scene in _list(e, "scenes", where):
            r = res_of(e, scene, where)
            rf = reference_of(e, scene, where)
            if rf is None:
                raise PlanError(f"{where}: a sweep needs `reference` (bench estimate reads its lpt layers)")
            for k in _list(e, "k", where, [40, 80, 160, 320]):
                stem = f"sweep/{scene}.k{k}"
                tasks.append(Task(
                    key=f"{stem}.csv", kind="sweep", label=f"sweep {scene} k {k}", scene=scene,
                    argv=("bench", "estimate", scene, *res_args(r), "--k", str(k),
                          "--reference", rf.path, "--overlaps", ",".join(f"{o:g}" for o in overlaps),
                          *_args(e, where), "--csv", f"{stem}.csv"),
                    checks=Checks((Check("csv", f"{stem}.csv",
                                         columns=("scene", "k", "overlap", "seconds", "rel_l1"),
                                         rows=len(overlaps) + 1),)),
                    inputs=(rf.path,), deps=ref_deps(rf), stdout=f"{stem}.md"))

    report = data.get("report")
    if report is not None:
        _unknown(report, "report", "report")

    seen: dict[str, Task] = {}
    for t in tasks:
        if t.key in seen:
            raise PlanError(f"{t.label} and {seen[t.key].label} both write {t.key}")
        seen[t.key] = t
    if not tasks:
        raise PlanError("plan: no tasks (add [[reference]], [[runs]], [[preprocess]], "
                        "[[approximation]] or [[sweep]] entries)")
    return Plan(tasks=tasks, report=report)


def _reference_tasks(e: dict, scene: str, refs: dict, res_of, res_args) -> list[Task]:
    """One reference of `scene`: a single `glimpse reference` for one seed; for several, a
    part per seed (``DIR/parts/SCENE.sSEED.exr``) and their combine (``DIR/SCENE.exr``)."""
    name = e.get("name", "{scene}").format(scene=scene)
    where = f"reference {name!r}"
    if name in refs:
        raise PlanError(f"{where}: two references of that name")
    spp = e.get("spp", 1024)
    if not isinstance(spp, int) or spp < 1:
        raise PlanError(f"{where}: `spp` (samples per part) must be a positive integer")
    if "seeds" in e:
        seeds = _list(e, "seeds", where)
    else:
        n = e.get("parts", 1)
        first = e.get("first_seed", DEFAULT_REFERENCE_SEED)
        seeds = list(range(first, first + n))
    if not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise PlanError(f"{where}: seeds must be non-negative integers")
    dup = sorted({s for s in seeds if seeds.count(s) > 1})
    if dup:
        raise PlanError(f"{where}: seed {', '.join(map(str, dup))} more than once — a reference "
                        "never renders one seed twice (its parts would not be independent)")
    r = res_of(e, scene, where)
    size = _size(r, where)
    d = e.get("dir", "ref")
    out = f"{d}/{scene}.exr"
    extra = _args(e, where)
    lp = e.get("light_particles")
    common = [*res_args(r), "--spp", str(spp)]
    if lp is not None:
        common += ["--light-particles", str(lp)]

    def checks(p: str, nseeds: int, seed_text: str) -> Checks:
        attrs = [("referenceSpp", str(spp * nseeds)), ("referenceSeed", seed_text)]
        if lp is not None:
            attrs.append(("referenceLightParticles", str(lp * nseeds)))
        return Checks((Check("exr", p, attrs=tuple(attrs), size=size),))

    tasks = []
    refs[name] = _Reference(name, scene, out, tuple(seeds), r, out)
    if len(seeds) == 1:
        s = seeds[0]
        return [Task(
            key=out, kind="reference", label=f"reference {name} seed {s}", scene=scene, seed=s,
            argv=("reference", scene, *common, "--seed", str(s), *extra, "-o", out),
            checks=checks(out, 1, str(s)), stdout=f"{d}/{scene}.txt", stderr=f"{d}/{scene}.txt")]
    keys = []
    for s in seeds:
        p = f"{d}/parts/{scene}.s{s}.exr"
        keys.append(p)
        tasks.append(Task(
            key=p, kind="part", label=f"reference part {name} seed {s}", scene=scene, seed=s,
            argv=("reference", scene, *common, "--seed", str(s), *extra, "-o", p),
            checks=checks(p, 1, str(s)), stdout=f"{d}/parts/{scene}.s{s}.txt",
            stderr=f"{d}/parts/{scene}.s{s}.txt"))
    tasks.append(Task(
        key=out, kind="combine",
        label=f"combine {name}: {len(seeds)} parts, seeds {'+'.join(map(str, seeds))}",
        scene=scene, seeds=tuple(seeds),
        argv=("reference", scene, "--combine", *keys, "-o", out),
        checks=checks(out, len(seeds), "+".join(map(str, seeds))),
        inputs=tuple(keys), deps=tuple(keys), stdout=f"{d}/{scene}.txt", stderr=f"{d}/{scene}.txt"))
    return tasks


@dataclass
class Selection:
    """What a run of the plan does: the tasks to run, those already complete on disk, and those
    not needed (parts of a reference that is already complete)."""

    todo: list[Task] = field(default_factory=list)
    complete: list[Task] = field(default_factory=list)
    not_needed: list[Task] = field(default_factory=list)
    why: dict[str, str] = field(default_factory=dict)  # key → why it is to do


def select(plan: Plan, root: Path) -> Selection:
    """Which tasks are to run: those whose checks fail on the files in `root`, except parts
    whose combined reference is complete (nothing then needs them)."""
    sel = Selection()
    done = {}
    for t in plan.tasks:
        why = t.checks.verify(root)
        done[t.key] = why is None
        if why is not None:
            sel.why[t.key] = why
    needed_by: dict[str, list[str]] = {}
    for t in plan.tasks:
        for d in t.deps:
            needed_by.setdefault(d, []).append(t.key)
    for t in plan.tasks:
        if done[t.key]:
            sel.complete.append(t)
        elif t.kind == "part" and needed_by.get(t.key) and all(
                done[k] for k in needed_by[t.key]):
            sel.not_needed.append(t)
        else:
            sel.todo.append(t)
    return sel
