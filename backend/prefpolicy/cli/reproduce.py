"""``prefpolicy reproduce``: the paper's Figure 1 (and ppl-ei), locally or on a Dask cluster."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from ..core.sim.cancer import CancerTreatment
from .common import fail


def _parse_spec(text: str, option: str, words: tuple[str, ...] = ()) -> dict:
    """``kind:name=value,…`` with numeric values (text for the names in ``words``), as
    ``{"kind": kind, name: value, …}``."""
    kind, _, rest = text.partition(":")
    spec: dict = {"kind": kind.strip()}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        name, eq, value = item.partition("=")
        if not eq:
            fail(f"{option} parameters are name=value, got {item!r}")
        if name.strip() in words:
            spec[name.strip()] = value.strip()
            continue
        try:
            spec[name.strip()] = float(value)
        except ValueError:
            fail(f"{option} parameter {name.strip()} must be a number, got {value!r}")
    return spec


def _parse_expert(text: str) -> dict:
    """``oracle``, ``mistake:epsilon=0.2``, ``stochastic:beta=5``, ``equal:delta=0.05``, …,
    and for a cohort ``oracle:criterion=worst`` (or ``cvar20``)."""
    return _parse_spec(text, "--expert", words=("criterion",))


def reproduce(
    runs: Annotated[int, typer.Option(min=1, help="Independent runs per method.")] = 41,
    calls: Annotated[int, typer.Option(min=2, help="Expert calls (policies demonstrated) per run.")
    ] = 60,
    clicks: Annotated[int | None, typer.Option(
        min=1, max=10_000,
        help="Run each method until the expert has made this many clicks (one per pair "
             "answered, k − 1 per ranking of k) instead of --calls expert calls.")] = None,
    methods: Annotated[str | None, typer.Option(
        help="Comma-separated methods, each optionally with settings of its own, "
             "e.g. ppl-parametric:gamma=5e5 (the paper's kernel width) or "
             "ppl-ei:prior_scale=1:rounds=100 (default: ppl-ei,ppl,ppl-parametric,es; "
             "with --panel, ppl-ei).")] = None,
    expert: Annotated[str, typer.Option(
        help="Emulated expert: oracle, stochastic:beta=B, mistake:epsilon=E, equal:delta=D, "
             "myopic:gamma=G or skip:threshold=T.")
    ] = "oracle",
    query_mode: Annotated[str | None, typer.Option(
        help="pair, ranking or archive (default: archive; with --panel, pair).")] = None,
    jobs: Annotated[int, typer.Option(help="Parallel workers (-1: one per core).")] = -1,
    seed: Annotated[int, typer.Option(help="Seed of the whole batch.")] = 0,
    c: Annotated[float | None, typer.Option("--C", help="RankSVM C (default: the learner's).")
    ] = None,
    centre: Annotated[str | None, typer.Option(
        help="Self-training centre, fixed or moving (default: the learner's).")] = None,
    start: Annotated[str, typer.Option(
        help="First policy of every run: random (the paper's, common to all methods of a "
             "run) or constant:dose=D.")] = "random",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("figure1"),
    cohort: Annotated[int | None, typer.Option(
        help="Train every run on a virtual cohort of this many patients (1 … 64; M0, W0 ~ "
             "U(0, 2), drawn per run) instead of the one default patient.")] = None,
    held_out: Annotated[int | None, typer.Option(
        min=0, max=100_000,
        help="Test the recommended policies on this many held-out patients (M0, W0 ~ "
             "U(0, 2)); default 1000 with --cohort, else 0 (none).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Run the batch on a Dask cluster: its scheduler's address (tcp://host:8786); "
             "needs the dask extra. The results equal a local run's.")] = None,
    settings: Annotated[str, typer.Option(
        help="Each method's settings besides those given: session (what a new session of "
             "that method and patient or cohort gets, the product's) or core (the "
             "learner's own defaults, the paper's where it gives them).")] = "session",
    panel: Annotated[str | None, typer.Option(
        help="Instead of Figure 1: a panel of emulated experts with these rates of "
             "mistakes (comma-separated, each in [0, 0.5)), answering in turn for --clicks "
             "clicks (default 60), its learner estimating each member's rate; beside it the "
             "same panel with every answer weighed alike, and each member alone.")] = None,
    overlap: Annotated[float, typer.Option(
        min=0.0, max=1.0,
        help="With --panel: the share of queries the next member answers too (a second "
             "opinion, within the clicks).")] = 0.0,
    as_json: Annotated[bool, typer.Option(
        "--json", help="With --panel: print the panel's figures as JSON "
                       "({\"clicks\", \"reliability\", \"ranked_correctly\", …}).")] = False,
) -> None:
    """Reproduce the paper's Figure 1: PPL vs (1+11)-ES vs PPL-Parametric, and ppl-ei."""
    import contextlib
    import time

    from tqdm import tqdm

    if panel is not None:
        if cohort is not None or scheduler is not None:
            fail("--panel runs on the one patient, locally: drop --cohort and --scheduler")
        _panel(panel, runs=runs, clicks=60 if clicks is None else clicks,
               method=methods or "ppl-ei", query_mode=query_mode or "pair", jobs=jobs,
               seed=seed, out=out if out != Path("figure1") else Path("panel"),
               settings=settings, as_json=as_json, overlap=overlap)
        return
    if as_json:
        fail("--json goes with --panel")
    methods = methods or "ppl-ei,ppl,ppl-parametric,es"
    query_mode = query_mode or "archive"

    from ..core.answers.experts import make_expert
    from ..core.learn.config import constant_dose_params
    from ..core.learn.learner import LearnerConfig
    from ..core.study.experiment import method_config, parse_method, run_batch
    from ..reports.reproduction import summary_markdown, write_reproduction
    from ..service.session_settings import new_session_settings

    chosen = [m.strip() for m in methods.split(",") if m.strip()]
    if not chosen:
        fail("--methods names no method")
    if len(set(chosen)) != len(chosen):
        fail("--methods names a method twice")
    spec = _parse_expert(expert)
    first = _parse_spec(start, "--start")
    try:
        overrides = {k: v for k, v in (("C", c), ("centre", centre)) if v is not None}
        if first["kind"] == "constant" and set(first) <= {"kind", "dose"}:
            dose = first.get("dose", 0.5)
            overrides["initial_params"] = constant_dose_params(dose).tolist()
        elif first != {"kind": "random"}:
            fail(f"--start must be random or constant:dose=D, got {start!r}")
        if cohort is not None:
            overrides["cohort"] = {"size": cohort}
        config = LearnerConfig(query_mode=query_mode, **overrides)
        if settings not in ("session", "core"):
            fail(f"--settings must be session or core, got {settings!r}")
        configs = {}
        for method in chosen:
            configs[method] = method_config(config, method)
            if settings == "session":
                name, given = parse_method(method)
                session = new_session_settings(name, cohort=config.cohort,
                                               given={*overrides, *given})
                configs[method] = LearnerConfig.from_dict(
                    {**config.to_dict(), **session, **given, "method": name})
        make_expert(dict(spec), np.random.default_rng(0))
    except ValueError as exc:
        fail(str(exc))
    total = runs * len(chosen)
    cluster = contextlib.ExitStack()
    if scheduler is not None:
        jobs = _dask_backend(cluster, scheduler)
    started = time.perf_counter()
    with cluster, tqdm(total=total, desc="runs", unit="run") as bar:
        def progress(stream):
            for item in stream:
                bar.update()
                yield item

        results = run_batch(chosen, runs, calls, config=config, expert=spec, seed=seed,
                            jobs=jobs, progress=progress, clicks=clicks, configs=configs)
    wall = time.perf_counter() - started
    budget = {"expert calls": calls} if clicks is None else {"clicks": clicks}
    meta = {"runs per method": runs, **budget, "expert": expert,
            "query mode": query_mode, "start": start,
            "C": config.C if config.C is not None else "per method (ppl 1000, ppl-parametric 10)",
            "centre": config.centre, "seed": seed, "settings": settings,
            "wall time": f"{wall:.1f} s"}
    if scheduler is not None:
        meta["Dask scheduler"] = scheduler
    training = ("one patient (M0 1.3, W0 0)" if cohort is None else
                f"a cohort of {cohort} patients drawn per run (M0, W0 ~ U(0, 2))")
    meta["trained on"] = training
    env = CancerTreatment(**config.patient)
    references = {"constant dose 0.5": float(env.rollout_doses([0.5] * env.horizon).score())}
    if cohort is not None:
        references = {}  # the one patient's figure says nothing of a cohort's scores
    held_out = (1000 if cohort is not None else 0) if held_out is None else held_out
    report = None
    if held_out:
        criterion = spec.get("criterion", "mean")
        report = _generalisation(results, held_out, seed, env.horizon, training,
                                 criterion if cohort is not None else None)
    paths = write_reproduction(results, out, meta, references, report)
    typer.echo(summary_markdown(results, meta, references, report))
    typer.echo("written: " + ", ".join(str(p) for p in paths.values()))


def _panel(text: str, *, runs: int, clicks: int, method: str, query_mode: str, jobs: int,
           seed: int, out: Path, settings: str, as_json: bool, overlap: float = 0.0) -> None:
    """``--panel``: the panel, the panel weighing answers alike, and each member alone."""
    import json
    import time

    from tqdm import tqdm

    from ..core.learn.learner import LearnerConfig
    from ..core.study.experiment import parse_method
    from ..core.study.panels import Variant, run_panels
    from ..reports.panels import ALIKE, PANEL, alone, panel_markdown, write_panel_files
    from ..service.session_settings import new_session_settings

    try:
        epsilons = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        fail(f"--panel is comma-separated rates of mistakes, got {text!r}")
    if not 1 <= len(epsilons) <= 10:
        fail(f"--panel names 1 to 10 members, got {len(epsilons)}")
    if not all(0 <= eps < 0.5 for eps in epsilons):
        fail(f"--panel's rates of mistakes lie in [0, 0.5), got {text!r}")
    if settings not in ("session", "core"):
        fail(f"--settings must be session or core, got {settings!r}")
    try:
        name, given = parse_method(method)
        if name != "ppl-ei":
            fail(f"--panel runs ppl-ei (the recommendation from evidence weighs the "
                 f"members), got {method!r}")
        chosen = new_session_settings(name, given=given) if settings == "session" else {}
        base = {**chosen, "recommend": "evidence", **given, "method": name,
                "query_mode": query_mode}
        # A new config, not a stored one: the defaults of today, not of stored configs.
        estimated = LearnerConfig(**{**base, "reliability": "estimated"})
        alike = LearnerConfig(**{**base, "reliability": "fixed"})
    except ValueError as exc:
        fail(str(exc))
    names = [f"expert-{k + 1}" for k in range(len(epsilons))]
    variants = {PANEL: Variant(estimated, overlap=overlap),
                ALIKE: Variant(alike, overlap=overlap)}
    if len(epsilons) > 1:
        variants.update({alone(n): Variant(estimated, (k,)) for k, n in enumerate(names)})
    started = time.perf_counter()
    with tqdm(total=runs * len(variants), desc="runs", unit="run",
              disable=as_json) as bar:
        def progress(stream):
            for item in stream:
                bar.update()
                yield item

        results = run_panels(variants, runs, clicks, epsilons, seed=seed, jobs=jobs,
                             progress=progress)
    meta = {"runs per variant": runs, "clicks": clicks, "panel": text, "overlap": overlap,
            "query mode": query_mode, "method": method, "settings": settings, "seed": seed,
            "wall time": f"{time.perf_counter() - started:.1f} s"}
    paths = write_panel_files(results, out, names, {**meta, "config": estimated.to_dict()})
    if as_json:
        doc = json.loads(paths["document"].read_text())
        typer.echo(json.dumps({k: v for k, v in doc.items() if k != "settings"}, indent=1))
        return
    typer.echo(panel_markdown(results, names, meta))
    typer.echo("written: " + ", ".join(str(p) for p in paths.values()))


def _generalisation(results, size: int, seed: int, horizon: int, training: str,
                    criterion: str | None) -> dict:
    """The held-out report; trained on a cohort (``criterion`` given), with the anchors
    found for that criterion."""
    from ..core.study.anchors import anchors
    from ..core.study.experiment import constant_generalisation, generalisation, held_out_patients

    patients = held_out_patients(size, seed)
    report = {"patients": size, "seed": seed, "training": training,
              "methods": generalisation(results, patients, horizon),
              "constant": {"dose": 0.5, **constant_generalisation(0.5, patients, horizon)}}
    if criterion is not None:
        typer.echo("finding the anchors (best constant dose, best open-loop schedule) …",
                   err=True)
        report["anchors"] = anchors(patients, seed, horizon, criterion)
    return report


def _dask_backend(stack, address: str) -> int:
    """Send joblib's work to the Dask cluster at ``address`` (inside ``stack``); the jobs."""
    try:
        import joblib
        from dask.distributed import Client
    except ImportError:
        fail("--scheduler needs Dask: pip install 'prefpolicy[dask]'")
    try:
        client = stack.enter_context(Client(address, timeout=15))
    except (OSError, TimeoutError, ValueError) as exc:
        fail(f"--scheduler: cannot reach a Dask scheduler at {address!r}: {exc}")
    stack.enter_context(joblib.parallel_config(backend="dask"))
    typer.echo(f"running on the Dask cluster at {address} "
               f"({len(client.scheduler_info()['workers'])} workers)", err=True)
    return -1
