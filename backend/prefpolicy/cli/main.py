"""The ``prefpolicy`` command line."""

from __future__ import annotations

import json
import os
import time
from functools import partial
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from ..core.sim.cancer import CancerTreatment, Trajectory
from ..core.sim.policy import N_PARAMS, random_params
from .audit import replay
from .common import DbOption, db_url, fail, migrate
from .reproduce import reproduce
from .users import users_app

app = typer.Typer(
    help="Teach a treatment policy from an expert's preferences.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Teach a treatment policy from an expert's preferences."""


def _load_params(path: Path) -> np.ndarray:
    """A JSON list of 41 numbers, or an object with a ``params`` list (as exports carry)."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        fail(f"parameter file {path} does not exist")
    except (OSError, ValueError) as exc:
        fail(f"cannot read parameter file {path}: {exc}")
    if isinstance(data, dict):
        if "params" not in data:
            fail(f"{path}: a JSON object must carry a 'params' list of {N_PARAMS} numbers")
        data = data["params"]
    if not isinstance(data, list):
        fail(f"{path}: expected a list of {N_PARAMS} numbers")
    return np.asarray(data, dtype=float)


def _parse_doses(text: str) -> np.ndarray:
    try:
        return np.array([float(x) for x in text.replace(" ", "").split(",") if x != ""])
    except ValueError:
        fail(f"--doses must be comma-separated numbers, got {text!r}")


def _table(traj: Trajectory) -> str:
    rows = [f"{'month':>5}  {'tumor':>8}  {'toxicity':>8}  {'dose':>6}  {'survival':>8}"]
    for t in range(traj.horizon + 1):
        dose = f"{traj.dose[t]:6.3f}" if t < traj.horizon else f"{'':6}"
        rows.append(f"{t:5d}  {traj.tumor[t]:8.4f}  {traj.toxicity[t]:8.4f}  {dose}  "
                    f"{traj.survival[t]:8.4f}")
    rows.append(f"score (max of tumor and toxicity, lower is better): {float(traj.score()):.4f}")
    return "\n".join(rows)


@app.command()
def simulate(
    doses: Annotated[str | None, typer.Option(
        help="Open-loop schedule: comma-separated doses in [0, 1], one per month.")] = None,
    params: Annotated[Path | None, typer.Option(
        help=f"JSON file with a policy's {N_PARAMS} parameters (a list, or {{\"params\": […]}}).")
    ] = None,
    seed: Annotated[int | None, typer.Option(
        help="Simulate a random policy θ ~ N(0, I) drawn with this seed.")] = None,
    tumor0: Annotated[float, typer.Option(help="Initial tumor size.")] = 1.3,
    toxicity0: Annotated[float, typer.Option(help="Initial toxicity.")] = 0.0,
    horizon: Annotated[int | None, typer.Option(
        help="Months of treatment (default: 12, or the length of --doses).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the trajectory as JSON.")] = False,
    html: Annotated[Path | None, typer.Option(
        help="Also write a plotly chart of the treatment to this HTML file.")] = None,
) -> None:
    """Simulate one treatment and print its monthly course."""
    given = [name for name, value in (("--doses", doses), ("--params", params), ("--seed", seed))
             if value is not None]
    if len(given) != 1:
        fail("give exactly one of --doses, --params or --seed"
              + (f" (got {', '.join(given)})" if given else ""))
    schedule = _parse_doses(doses) if doses is not None else None
    if horizon is None:
        horizon = len(schedule) if schedule is not None else 12
    try:
        env = CancerTreatment(tumor0=tumor0, toxicity0=toxicity0, horizon=horizon)
        if schedule is not None:
            traj = env.rollout_doses(schedule)
        elif params is not None:
            traj = env.rollout(_load_params(params))
        else:
            traj = env.rollout(random_params(np.random.default_rng(seed)))
    except ValueError as exc:
        fail(str(exc))
    if as_json:
        typer.echo(json.dumps({**traj.to_dict(), "score": float(traj.score())}))
    else:
        typer.echo(_table(traj))
    if html is not None:
        from ..reports.charts import trajectory_figure

        trajectory_figure(traj).write_html(html, include_plotlyjs=True)
        typer.echo(f"chart written to {html}", err=as_json)


app.command()(reproduce)
app.command()(replay)


# ---------------------------------------------------------------- the service
db_app = typer.Typer(help="The session database.", no_args_is_help=True)
app.add_typer(db_app, name="db")

@db_app.command("upgrade")
def db_upgrade(db: DbOption = None) -> None:
    """Apply the database migrations up to the newest schema."""
    migrate(db_url(db))


app.add_typer(users_app, name="users")


def _announce_first_start(url: str, host: str, port: int, public_url: str | None) -> None:
    """Print a one-time sign-in link when nobody can sign in yet (as Jupyter does)."""
    from ..service.accounts import Accounts
    from ..store import Database

    db = Database(url)
    try:
        accounts = Accounts(db)
        link = accounts.first_start_link()
        signed_in = [] if link is not None else accounts.signed_in_browsers()
    finally:
        db.dispose()
    if link is None:
        if signed_in == ["local"]:
            typer.echo("\n'local' is signed in in a browser: no new sign-in link is printed. "
                       "For one (another browser, say), run `prefpolicy users link`.\n", err=True)
        return
    if public_url:
        base = public_url.rstrip("/")
    else:
        shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
        base = f"http://[{shown}]:{port}" if ":" in shown else f"http://{shown}:{port}"
    typer.echo("\nNo one can sign in yet. To sign in as 'local', open this one-time link:\n\n"
               f"    {base}/?signin={link}\n\n"
               "(valid for 24 hours, once; `prefpolicy users add NAME` creates an account "
               "with a password)\n", err=True)


@app.command()
def serve(
    host: Annotated[str, typer.Option(help="Interface to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=0, max=65535, help="Port to listen on.")] = 8000,
    db: DbOption = None,
    workers: Annotated[int, typer.Option(min=1, help="Server processes.")] = 1,
    job_workers: Annotated[int, typer.Option(
        min=0, envvar="PREFPOLICY_JOB_WORKERS",
        help="Processes that run replays and imports as jobs (one pool whatever --workers; "
             "0: jobs wait for a server that has them).")] = 1,
    public_url: Annotated[str | None, typer.Option(
        envvar="PREFPOLICY_PUBLIC_URL",
        help="The address users open (behind a proxy or a published container port), "
             "for the first start's sign-in link; default http://HOST:PORT.")] = None,
    forwarded_allow_ips: Annotated[str | None, typer.Option(
        envvar="FORWARDED_ALLOW_IPS",
        help="Addresses of the HTTPS proxies whose X-Forwarded-For / -Proto are believed "
             "(comma-separated, * for any): the client's address for the sign-in rate "
             "limit, and https for a Secure cookie. Default 127.0.0.1.")] = None,
) -> None:
    """Serve the REST API (OpenAPI docs at /docs), migrating the database first.

    With no account yet, a one-time sign-in link for the user 'local' is printed.
    Replays and imports too long for a request run in a pool of ``--job-workers``
    processes started here, beside the server's."""
    from ..server import workers as processes

    url = db_url(db)
    migrate(url)
    try:  # before a sign-in link is made: a server that cannot listen needs none
        processes.check_free(host, port)
    except processes.StartupFailed as exc:
        fail(str(exc))
    _announce_first_start(url, host, port, public_url)
    pool = _job_pool(url, job_workers)
    try:
        _serve(url, host, port, workers, forwarded_allow_ips)
    finally:
        if pool is not None:
            pool.stop()


def _job_pool(url: str, size: int):
    """The server's one pool of job workers (none for ``size`` 0), started."""
    if size == 0:
        return None
    from ..server.pool import ProcessPool
    from ..service.jobs import Jobs, worker_name
    from ..service.sessions import Service
    from ..store import Database

    jobs = Jobs(Service(Database(url)))
    return ProcessPool("prefpolicy.service.jobs:work", (url,), size,
                       on_exit=lambda pid: jobs.reap_worker(worker_name(pid))).start()


def _serve(url: str, host: str, port: int, workers: int, forwarded_allow_ips) -> None:
    import os

    import uvicorn

    from ..server import workers as processes

    if workers == 1:
        from ..api import Settings, create_app

        uvicorn.run(create_app(Settings(database_url=url, migrate=False)), host=host, port=port,
                    forwarded_allow_ips=forwarded_allow_ips)
        return
    # Worker processes start afresh: they learn the database (already migrated)
    # and the one-BLAS-thread rule of main() from the environment.
    os.environ.update(PREFPOLICY_DB=url, PREFPOLICY_MIGRATE="0")
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    if not processes.available():
        uvicorn.run(processes.APP, factory=True, host=host, port=port, workers=workers,
                    forwarded_allow_ips=forwarded_allow_ips)
        return
    try:
        processes.serve(workers, host, port, forwarded_allow_ips=forwarded_allow_ips)
    except processes.StartupFailed as exc:
        fail(str(exc))


BENCH_SIZES = "10,50,200,400"
QUICK_SIZES = "3,5"
# --quick exercises every measurement at a toy scale, for a test.
QUICK_REPRODUCE = ("--runs", "2", "--calls", "4", "--methods", "ppl,es", "--jobs", "1")
QUICK_SETTINGS = {"rounds": 3, "offspring": 5}


def _sizes(text: str, option: str) -> list[int]:
    try:
        sizes = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        fail(f"{option} must be comma-separated integers, got {text!r}")
    if not sizes or sizes[0] < 2:
        fail(f"{option} must list archive sizes of at least 2")
    return sizes


@app.command()
def bench(
    out: Annotated[Path, typer.Option(help="JSON results; a markdown table is written beside it.")
    ] = Path("docs/benchmarks.json"),
    sizes: Annotated[str | None, typer.Option(
        help=f"Archive sizes for the learner iteration [default: {BENCH_SIZES}].")] = None,
    api_sizes: Annotated[str | None, typer.Option(
        help="Archive sizes for the API latency, in pair, ranking and archive modes "
             "[default: 10,50,200,400 in pair and ranking modes, 10,50,200 in archive mode]."
    )] = None,
    repeats: Annotated[int | None, typer.Option(
        min=1, help="Repeats per figure, medians reported [default: 5].")] = None,
    api: Annotated[bool, typer.Option(
        help="Also measure the API: answer → next query latency, the throughput "
             "of a 2-worker (and a 1-worker) server under 20 concurrent clients, and "
             "another user's answers while a replay and an import run as jobs.")] = True,
    reproduce: Annotated[bool, typer.Option(
        help="Also time `prefpolicy reproduce` with its defaults.")] = True,
    cohort: Annotated[bool, typer.Option(
        help="Also time one expert call with cohorts of 1, 16 and 64 patients, and the "
             "compiled rollout against numpy's.")] = True,
    storage: Annotated[bool, typer.Option(
        help="Also measure one session's snapshot bytes after 40 and 400 answers.")] = True,
    throughput_db: Annotated[str | None, typer.Option(
        help="Database of the throughput server (default: a temporary SQLite file); "
             "its sessions are left there.")] = None,
    load_clients: Annotated[str, typer.Option(
        help="The throughput's clients: 'asyncio' (aiohttp clients on one event loop, "
             "one connection each) or 'httpx' (a thread and an httpx client each, which "
             "take far more of the server's cores).")] = "asyncio",
    quick: Annotated[bool, typer.Option(
        help=f"Toy scale, for a test: sizes {QUICK_SIZES}, one repeat, 4 clients, "
             "a small reproduce.")] = False,
) -> None:
    """Measure the simulator, the learner, the API and reproduce; write JSON and markdown."""
    import platform

    from ..bench import runner as b
    from ..bench.load import CLIENTS
    from ..server.threads import kernels

    if load_clients not in CLIENTS:
        raise typer.BadParameter(f"one of {', '.join(CLIENTS)}", param_hint="--load-clients")
    archive_sizes = _sizes(sizes or (QUICK_SIZES if quick else BENCH_SIZES), "--sizes")
    if api_sizes or quick:
        chosen = _sizes(api_sizes or QUICK_SIZES, "--api-sizes")
        latency_plan = {mode: chosen for mode in ("pair", "ranking", "archive")}
    else:
        from ..bench.api import DEFAULT_PLAN as latency_plan
    repeats = repeats or (1 if quick else 5)
    say = partial(typer.echo, err=True)
    results: dict = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, "
                                f"Python {platform.python_version()}, {kernels()}",
                     "quick": quick, "repeats": repeats, "load_average": {}, "speed": {},
                     "elapsed_seconds": {}}
    # Noted before each part: the machine may be busy with other work.
    load, elapsed = results["load_average"], results["elapsed_seconds"]
    began = time.perf_counter()

    def mark(point: str) -> None:
        load[point] = b.load_average()
        elapsed[point] = round(time.perf_counter() - began, 1)

    mark("start")
    results["speed"]["start"] = b.speed()
    say("simulator …")
    results["simulator"] = b.simulator_throughput(repeats=5 if quick else 50)
    mark("learner")
    # --quick: the paper's 20 rounds, not a new session's longer search (a toy scale).
    results["learner"] = b.learner_iterations(archive_sizes, repeats=repeats, progress=say,
                                              rounds=20 if quick else None)
    from ..bench.fit import ranking_fit

    say("RankSVM fit: exact against liblinear …")
    mark("fit")
    results["fit"] = ranking_fit((10, 20) if quick else (50, 200, 400), repeats=repeats)
    if cohort:
        from ..bench.cohort import cohort_calls, new_cohort_calls

        say("cohorts: one expert call with 1, 16 and 64 patients …")
        mark("cohort")
        results["cohort"] = cohort_calls((1, 4) if quick else (1, 16, 64), repeats=repeats,
                                         calls=3 if quick else 10, progress=say)
        say("a new cohort session's call, either search …")
        results["new_cohort"] = new_cohort_calls((4,) if quick else (16, 64),
                                                 calls=3 if quick else 10, repeats=repeats,
                                                 progress=say)
        from ..bench.numerics import numerics_calls

        say("a new session's call in native and in portable numerics …")
        # Three times the repeats: these are short calls, and ratios of them.
        results["numerics"] = numerics_calls(calls=3 if quick else 10, repeats=3 * repeats,
                                             quick=quick, progress=say)
        from ..bench.compiled import rollout_rows

        say("the compiled rollout against numpy, 1, 16 and 64 patients …")
        mark("kernel")
        results["kernel"] = rollout_rows((1, 4) if quick else (1, 16, 64),
                                         policies=200 if quick else None, repeats=repeats,
                                         progress=say)
    if api:
        from ..bench.api import answer_latency, auth_costs
        from ..bench.load import throughput_comparison

        say("API: answer → next query …")
        mark("api")
        results["api"] = answer_latency(latency_plan, repeats * 4)
        say("API: credentials …")
        results["auth"] = auth_costs(repeats=3 if quick else 20)
        if quick:
            clients = {"clients": 4, "answers": 2, "workers": (2,), "repeats": 1,
                       "settings": QUICK_SETTINGS}
        else:  # 1 worker is the baseline of the ratio
            clients = {"clients": 20, "answers": 20, "workers": (1, 2), "repeats": 3}
        mark("throughput")
        results["throughput"] = throughput_comparison(**clients, db_url=throughput_db,
                                                      client=load_clients, progress=say)
        from ..bench.jobs import job_latency

        say("API: other users' answers while replays and imports run as jobs …")
        mark("jobs")
        results["jobs"] = (job_latency(answers=80, timed=3, repeats=1) if quick
                           else job_latency())
    if storage:
        from ..bench.storage import snapshot_bytes

        say("storage: one session's snapshots after 40 and 400 answers …")
        mark("storage")
        results["storage"] = snapshot_bytes((5, 10) if quick else (40, 400))
    if reproduce:
        say("prefpolicy reproduce …")
        mark("reproduce")
        results["reproduce"] = b.reproduce_wall_time(QUICK_REPRODUCE if quick else ())
    mark("end")
    results["speed"]["end"] = b.speed()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    table = b.markdown(results)
    out.with_suffix(".md").write_text(table)
    typer.echo(table)


def main() -> None:
    from ..server.allocator import keep_freed_memory
    from ..server.threads import one_thread

    keep_freed_memory()
    with one_thread():
        app()


if __name__ == "__main__":
    main()
