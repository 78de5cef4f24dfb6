"""The ``navscope`` command: each command is a thin shell over a library function.

Exit codes: 0 success, 1 a check failed (``navscope test``) or trials of a campaign failed (``navscope
campaign``, which keeps every finished trial's results), 2 bad input or usage.
Library modules are imported inside the commands so that ``navscope --help`` stays fast.
"""

from __future__ import annotations

import sys
from contextlib import nullcontext
from pathlib import Path

import typer
from rich.console import Console
from typer.core import TyperGroup

from navscope import __version__
from navscope.errors import InputError, NavscopeError
from navscope.rundir import RunDir, load_run


def _quiet_flags(cmd):
    """On/off flags take no value: their help shows no type (typer >= 0.29 prints ``<bool>`` on each).
    Applied to every command and sub-command as the group hands it out, so commands added later get it too."""
    if getattr(cmd, "_navscope_quiet", False):
        return cmd
    get_params = cmd.get_params

    def params(ctx):
        out = get_params(ctx)
        for p in out:
            if getattr(p, "is_flag", False) and p.metavar is None:
                p.metavar = ""
        return out

    cmd.get_params = params
    if hasattr(cmd, "get_command"):
        get_command = cmd.get_command

        def command(ctx, name):
            sub = get_command(ctx, name)
            return _quiet_flags(sub) if sub is not None else None

        cmd.get_command = command
    cmd._navscope_quiet = True
    return cmd


def _opt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def _say(message: str) -> None:
    """A plain line on stderr (what a command did, where it wrote), never wrapped into the middle of a path."""
    console.print(message, highlight=False, markup=False, soft_wrap=True)


class _Group(TyperGroup):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        _quiet_flags(self)


app = typer.Typer(
    cls=_Group,
    name="navscope",
    help="Find where robot navigation solutions break: simulate, run, evaluate, identify singularities, report.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"navscope {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """navscope: a testbed for navigation solutions and their performance singularities."""


# what a command turns into a one-line message and exit code 2: navscope's own errors, and the operating
# system's (no permission, a path below a file, a full disk) with the path they name
_ERRORS = (NavscopeError, OSError)


def _message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, NavscopeError):
        what = exc.strerror or type(exc).__name__
        where = exc.filename if exc.filename is not None else "?"
        other = f" -> {exc.filename2}" if getattr(exc, "filename2", None) is not None else ""
        return f"{where}{other}: {what}; check the path, its folder and their permissions"
    return str(exc)


def _fail(exc: BaseException) -> None:
    """Print ``error: <message>`` to standard error and exit with code 2; the message is printed as it is (no
    markup: square brackets in a path or a key stay text; not wrapped, so that a path can be copied)."""
    from rich.text import Text

    console.print(Text.assemble(("error:", "bold red"), " ", _message(exc)), highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _refuse_existing(path: Path, force: bool, what: str) -> None:
    """Outputs are never overwritten without --force: an existing file, or a folder that is not empty."""
    from navscope.errors import InputError

    if force or not path.exists():
        return
    if path.is_dir() and not any(path.iterdir()):
        return
    raise InputError(f"{path}: exists already; give another {what} or add --force to replace it")


def _print_json(data) -> None:
    """A command's result as strict JSON on standard output (NaN and infinity as null), for scripts and CI."""
    import json

    from navscope.base.jsonsafe import json_safe

    typer.echo(json.dumps(json_safe(data), indent=2, default=str))


#: one default for the same option in every command
DEFAULT_SEED = 1
JSON_HELP = "Print the result as JSON on standard output (the tables go away; messages stay on standard error)."
FORCE_HELP = "Replace an existing output."


# --------------------------------------------------------------------------------------------- testbed
@app.command()
def simulate(
    world: str = typer.Option(..., "--world", help="A built-in world name or a world YAML file."),
    seed: int = typer.Option(
        DEFAULT_SEED, "--seed", help="Random seed (same world + seed = same dataset, bit for bit)."
    ),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Output dataset, its format from the name: .mcap, .clf (CARMEN), or a folder name for a ROS 2 bag "
        "(.bag, a ROS 1 bag, is refused).",
    ),
    duration: float | None = typer.Option(
        None, "--duration", help="Simulated seconds (default: until the route ends)."
    ),
    rate_laser: float | None = typer.Option(
        None, "--rate-laser", help="Laser rate in Hz (default 10, or the profile's)."
    ),
    profile: str | None = typer.Option(
        None,
        "--profile",
        help="A robot profile fitted from a real log (`navscope calibrate`), or a shipped one: intel, fr079. "
        "Its laser, odometry and operator replace the defaults.",
    ),
    sets: list[str] = typer.Option(
        [],
        "--set",
        metavar="KEY=VALUE",
        help="KEY=VALUE parameter override: laser.noise, laser.rate, drive.speed, floor.friction, ins.sigma, encoders.scale_error, encoders.track_error, encoders.diameter_ratio, operator.variability (see navscope.sim.OVERRIDE_KEYS).",
    ),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Simulate a world with the physics testbed and write a reference dataset.

    Built-in worlds: dm-mapping, corridor, round-room, box-room, slippery, real-quirks (odometry stalls and an interlaced laser).
    """
    try:
        from navscope.cli.present import ProgressBars
        from navscope.errors import ConfigError
        from navscope.sim import simulate_to_file

        _refuse_existing(out, force, "--out")
        overrides = {}
        for item in sets:
            key, sep, value = item.partition("=")
            if not sep or not key.strip():
                raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
            overrides[key.strip()] = value.strip()
        with ProgressBars(console, units={"simulate": "s"}) as bars:
            path = simulate_to_file(
                world,
                seed=seed,
                out=out,
                duration=duration,
                rate_laser=rate_laser,
                progress=bars,
                overrides=overrides or None,
                profile=profile,
            )
    except _ERRORS as exc:
        _fail(exc)
    _say(f"wrote the dataset {path} (see `navscope info {path}`)")
    typer.echo(str(path))


# --------------------------------------------------------------------------------------------- generated worlds
world_app = typer.Typer(help="Generated worlds for the testbed.", no_args_is_help=True)
app.add_typer(world_app, name="world")


@world_app.command("generate")
def world_generate(
    seed: int = typer.Option(DEFAULT_SEED, "--seed", help="Random seed (same seed and options = the same world)."),
    kind: str = typer.Option("office", "--kind", help="office, warehouse, maze or corridor-rich."),
    out: Path = typer.Option(..., "--out", help="The world YAML file to write."),
    benign: bool = typer.Option(False, "--benign", help="No contact, no faults, no slippery floor, bumps or movers."),
    max_duration: float = typer.Option(
        90.0,
        "--duration",
        "--max-duration",
        help="The route's simulated seconds at most (--max-duration: the old name).",
    ),
    profile: str | None = typer.Option(
        None,
        "--profile",
        help="A profile (`navscope calibrate`, or intel, fr079, hokuyo): clutter and off-axis things enough for "
        "its log's straight and off-axis share of the scans.",
    ),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    """Write a random, valid world (walls, rooms, doorways, obstacles; unless --benign also slippery patches,
    bumps, a mover, laser faults and a wall hit) whose route is collision-free."""
    try:
        from navscope.errors import ConfigError
        from navscope.sim.generate import KINDS, write_world

        if kind not in KINDS:  # the arguments first, then whether the output may be written
            raise ConfigError(f"--kind {kind!r}: unknown kind; expected one of {', '.join(KINDS)}")
        _refuse_existing(out, force, "--out")
        scene: dict[str, float] = {}
        if profile is not None:
            from navscope.calibrate import load_profile
            from navscope.calibrate.scene import scene_options

            fit = scene_options(load_profile(profile), seed, kind, benign=benign, max_duration=max_duration)
            scene = {"clutter": fit.clutter, "off_axis": fit.off_axis}
        path = write_world(out, seed, kind, benign=benign, max_duration=max_duration, **scene)
    except _ERRORS as exc:
        _fail(exc)
    if profile is not None:
        _say(
            f"clutter {fit.clutter:g} per metre of route, {100 * fit.off_axis:.0f} % of it turned: straight share "
            f"{fit.straight_share:.2f} (the profile's {_opt(fit.target_straight)}), off-axis share "
            f"{fit.off_axis_share:.2f} (the profile's {_opt(fit.target_off_axis)})"
        )
    _say(f"wrote the world {path} (next: `navscope simulate --world {path} --out W.mcap`)")
    typer.echo(str(path))


# --------------------------------------------------------------------------------------------- datasets
@app.command()
def info(
    dataset: Path = typer.Argument(..., help="A dataset: .mcap, ROS 1 .bag, ROS 2 bag folder, CARMEN .clf/.log(.gz)."),
    lenient: bool = typer.Option(False, "--lenient", help="Skip bad records and report how many."),
    topic: list[str] = typer.Option(
        [],
        "--topic",
        metavar="STREAM=TOPIC",
        help="STREAM=TOPIC (streams: scans, odom, wheels, imu, ins, ground_truth) or a bare topic; CARMEN: scans=RLASER.",
    ),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Show a dataset's streams, counts, duration, rates, beams, field of view, range limits, gaps, events."""
    try:
        from navscope.cli.present import print_info
        from navscope.io import parse_topic_options
        from navscope.io.info import describe

        summary = describe(dataset, lenient=lenient, topics=parse_topic_options(topic))
        if as_json:
            _print_json(summary)
        else:
            print_info(summary)
    except _ERRORS as exc:
        _fail(exc)


@app.command()
def convert(
    src: Path = typer.Argument(..., help="Input dataset."),
    dst: Path = typer.Argument(
        ..., help="Output: .mcap, .clf (CARMEN), .tum / .kitti (trajectory), or a ROS 2 bag folder."
    ),
    lenient: bool = typer.Option(False, "--lenient", help="Skip bad records and report how many."),
    topic: list[str] = typer.Option(
        [], "--topic", metavar="STREAM=TOPIC", help="STREAM=TOPIC or a bare topic, to choose the input's topics."
    ),
) -> None:
    """Convert a dataset between formats."""
    try:
        from navscope.io import convert_report, parse_topic_options

        path, lines = convert_report(src, dst, lenient=lenient, topics=parse_topic_options(topic))
        for line in lines:
            console.print(line, highlight=False, markup=False)
    except _ERRORS as exc:
        _fail(exc)
    typer.echo(str(path))


# --------------------------------------------------------------------------------------------- navigation solutions
@app.command()
def run(
    dataset: Path = typer.Argument(..., help="The dataset to run the solutions on."),
    out: Path = typer.Option(..., "--out", help="The run directory to write."),
    solutions: str | None = typer.Option(
        None,
        "--solutions",
        help="Comma-separated solution names: ground-truth, encoder, ins, vo-nn-at, vo-nn-dist, vo-interp-at, "
        "vo-interp-dist, vo-plicp-at (also vo-plicp-dist, and vo-plicp-map: plicp-at against a local map) and "
        "installed plug-ins (default: all that apply). "
        "ground-truth is always kept where the dataset has it: it is the reference of evaluate and singularities.",
    ),
    config: Path | None = typer.Option(
        None, "--config", help="A YAML file: 'vo:' and 'vo-<variant>:' IcpParams overrides, plug-in sections."
    ),
    guess_policy: str | None = typer.Option(
        None,
        "--guess-policy",
        help="VO first guess per step (IcpParams.guess_policy, over the --config file's): robust (the default: "
        "the encoder, checked against constant velocity), encoder, constant-velocity or none.",
    ),
    map_policy: str | None = typer.Option(
        None,
        "--map",
        help="What every VO solution matches each scan against: none (the scan before it) or local (a local map "
        "of keyframes near the robot; parameters keyframe_distance, keyframe_angle, map_radius, map_keyframes, "
        "map_capacity). Default: each solution's own (vo-plicp-map: local, the others: none).",
    ),
    imports: list[str] = typer.Option(
        [],
        "--import",
        metavar="NAME=FILE",
        help="Add an external trajectory: NAME=FILE.tum, NAME=poses.txt:times.txt (KITTI) or NAME=BAG[:/topic] "
        "(an Odometry topic). Repeatable.",
    ),
    lenient: bool = typer.Option(False, "--lenient", help="Skip bad records of the dataset and report how many."),
    build_ref: bool = typer.Option(
        False, "--reference", help="Also build the per-pair reference from the scans (as `navscope reference`)."
    ),
    relations: Path | None = typer.Option(
        None, "--relations", help="With --reference: a relations file checked against the scans."
    ),
    topic: list[str] = typer.Option(
        [], "--topic", metavar="STREAM=TOPIC", help="STREAM=TOPIC or a bare topic, to choose the dataset's topics."
    ),
) -> None:
    """Run navigation solutions on a dataset and write the run directory.

    The run is written next to --out and put in place when it is complete: a failing run keeps an earlier one."""
    try:
        from navscope.cli.present import ProgressBars
        from navscope.io import parse_topic_options
        from navscope.nav import run_solutions

        if relations is not None and not build_ref:
            raise InputError("--relations: only with --reference (evaluate takes its own --relations)")
        if solutions is not None:
            names = [n.strip() for n in solutions.split(",") if n.strip()]
            if names and "ground-truth" not in names:  # the reference stays: evaluate needs it
                names.insert(0, "ground-truth")
            solutions = ",".join(names)
        with ProgressBars(console) as bars:
            path = run_solutions(
                dataset,
                out,
                solutions=solutions,
                config=config,
                guess_policy=guess_policy,
                imports=imports,
                progress=bars,
                lenient=lenient,
                topics=parse_topic_options(topic) if topic else None,
                map_policy=map_policy,
            )
        if build_ref:
            from navscope.cli.present import print_reference
            from navscope.reference import build_reference

            with ProgressBars(console) as bars:
                summary = build_reference(path, relations=relations, progress=bars)
            print_reference(summary, console)
        from navscope.rundir import failed_solutions

        failed = failed_solutions(path)
    except _ERRORS as exc:
        _fail(exc)
    _say(f"wrote the run directory {path} (next: `navscope evaluate {path}`)")
    typer.echo(str(path))
    if failed:  # the run keeps the others; a script sees that not everything it asked for was done
        from rich.text import Text

        for name, error in failed.items():
            console.print(
                Text.assemble(("error:", "bold red"), f" solution {name} failed: {error}"),
                highlight=False,
                soft_wrap=True,
            )
        raise typer.Exit(1)


@app.command()
def reference(
    run_dir: Path = typer.Argument(..., help="A run directory (of a dataset with laser scans)."),
    relations: Path | None = typer.Option(
        None, "--relations", help="A relations file: checked against the scans, its sound local relations used."
    ),
    neighbours: int = typer.Option(10, "--neighbours", help="Each scan is matched against this many next scans."),
    window: float = typer.Option(3.0, "--window", help="... within this many seconds."),
    relations_tol: float = typer.Option(
        0.001,
        "--relations-tol",
        help="A relation's stamps name the scans within this many seconds (FR079's are approximate: 0.1).",
    ),
) -> None:
    """Build a per-pair reference from the run's own scans: RUN/reference/ (a multi-scan graph, its twin with a
    second matcher, the relations check). `navscope evaluate` and `navscope singularities --score` then use it."""
    try:
        from navscope.cli.present import ProgressBars, print_reference
        from navscope.reference import ReferenceOptions, build_reference

        opts = ReferenceOptions(neighbours=neighbours, window_s=window, relations_tol_s=relations_tol)
        with ProgressBars(console) as bars:
            summary = build_reference(run_dir, relations=relations, options=opts, progress=bars)
        print_reference(summary, console)
    except _ERRORS as exc:
        _fail(exc)
    _say(f"wrote {RunDir(run_dir).reference_dir} (next: `navscope evaluate {run_dir}`)")
    typer.echo(str(RunDir(run_dir).reference_dir))


@app.command()
def calibrate(
    log: Path = typer.Argument(..., help="A real log (any format `navscope info` reads)."),
    out: Path = typer.Option(..., "--out", help="The profile YAML file to write."),
    reference_run: Path | None = typer.Option(
        None,
        "--reference",
        help="The run folder of this log with its per-pair reference (`navscope reference RUN`): the truth of the "
        "motion. Without it: the log's ground truth, else vo-plicp-at stands in (and the profile says so).",
    ),
    name: str | None = typer.Option(None, "--name", help="The profile's name (default: the log's file name)."),
    topic: list[str] = typer.Option(
        [], "--topic", metavar="STREAM=TOPIC", help="STREAM=TOPIC or a bare topic, to choose the log's topics."
    ),
    refine: bool = typer.Option(
        True,
        "--refine/--no-refine",
        help="Then find the simulator settings that reproduce the odometry's systematic errors and the speed "
        "(three simulated 300 s drives; --no-refine: the measured figures as they are).",
    ),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Fit a profile of the robot, its sensors, its operator and its scenes from a real log: every parameter
    with its estimate and spread. `navscope simulate --profile PROFILE.yaml` reproduces it."""
    try:
        from navscope.base.atomic import write_text as write_text_atomic
        from navscope.calibrate import calibrate as fit
        from navscope.cli.present import print_profile

        _refuse_existing(out, force, "--out")
        from navscope.io import parse_topic_options

        topics = parse_topic_options(topic) if topic else None
        cal = fit(log, reference=reference_run, name=name, refine=refine, topics=topics)
        write_text_atomic(out, cal.profile.to_yaml())
    except _ERRORS as exc:
        _fail(exc)
    if as_json:
        _print_json(cal.profile.model_dump(mode="json"))
    else:
        print_profile(cal.profile, console)
    _say(f"wrote the profile {out} (next: `navscope simulate --world WORLD --profile {out} --out sim.mcap`)")


@app.command("compare-model")
def compare_model(
    real: Path = typer.Argument(..., help="The real log."),
    simulated: list[Path] = typer.Argument(..., help="One or more simulated logs (pooled)."),
    reference_run: Path | None = typer.Option(
        None, "--reference", help="The real log's run folder with its per-pair reference (`navscope reference`)."
    ),
    peer: Path | None = typer.Option(
        None, "--peer", help="Another real log of the same scanner family: its distance to REAL joins the spread."
    ),
    peer_reference: Path | None = typer.Option(None, "--peer-reference", help="The peer's run folder."),
    topic: list[str] = typer.Option(
        [], "--topic", metavar="STREAM=TOPIC", help="STREAM=TOPIC or a bare topic, to choose the logs' topics."
    ),
    out: Path | None = typer.Option(None, "--out", help="A folder for comparison.json and a figure per statistic."),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Is the testbed as hard as the robot? Every statistic of the real log against the simulated ones, with
    its distance (KS D, log ratio or difference), the same distance between the real log's halves, and a
    verdict per row."""
    try:
        from navscope.calibrate.compare import compare_model as cmp
        from navscope.cli.present import print_comparison
        from navscope.io import parse_topic_options

        topics = parse_topic_options(topic) if topic else None
        result = cmp(
            real, list(simulated), reference=reference_run, peer=peer, peer_reference=peer_reference, topics=topics
        )
        if out is not None:
            from navscope.calibrate.compare import write_comparison

            write_comparison(result, out)
    except _ERRORS as exc:
        _fail(exc)
    if as_json:
        _print_json(result.to_dict())
    else:
        print_comparison(result, console)
    if out is not None:
        _say(f"wrote {out / 'comparison.json'} and its figures")


@app.command()
def evaluate(
    run_dir: Path = typer.Argument(..., help="A run directory, or with --reference an estimate's trajectory file."),
    reference: str | None = typer.Option(
        None,
        "--reference",
        metavar="TRAJ",
        help="A reference trajectory (TUM, KITTI poses.txt:times.txt, a bag's Odometry topic) in the ground "
        "truth's place, with evo's conventions; given a trajectory file instead of RUN, that file against it.",
    ),
    t_offset: float = typer.Option(0.0, "--t-offset", help="With --reference: add to the estimate's stamps (s)."),
    t_max_diff: float = typer.Option(
        0.01, "--t-max-diff", help="With --reference: pair stamps at most this many seconds apart (evo's 0.01)."
    ),
    relations: Path | None = typer.Option(None, "--relations", help="A relations file (Kuemmerle et al.)."),
    align: str = typer.Option("se2", "--align", help="Alignment for ATE: none, first or se2."),
    relations_tol: float = typer.Option(
        0.001,
        "--relations-tol",
        min=0.0,
        max=0.1,
        help="Match relation times to trajectory stamps within this many seconds (at most 0.1 s: a wider "
        "window matches a relation to a neighbouring scan).",
    ),
    relations_match: str = typer.Option(
        "stamp",
        "--relations-match",
        help="stamp: the pose at the nearest stamp within --relations-tol; interpolate: between samples.",
    ),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Evaluate every solution of a run against ground truth and/or relations.

    Writes RUN/evaluation.json and RUN/errors/<solution>.parquet (error series against ground truth)."""
    try:
        from navscope.cli.present import print_summary
        from navscope.evaluate import evaluate_files, evaluate_run

        if reference is not None and not run_dir.is_dir():  # two trajectory files, as evo_ape takes them
            if relations is not None:
                raise InputError("--relations: relations need a run directory, not a trajectory file")
            result = evaluate_files(reference, str(run_dir), align=align, t_offset=t_offset, t_max_diff=t_max_diff)
            if as_json:
                _print_json(result)
            else:
                print_summary(result)
            return
        with console.status("evaluating every solution", spinner="dots"):
            result = evaluate_run(
                run_dir,
                relations=relations,
                align=align,
                relations_tol=relations_tol,
                relations_match=relations_match,
                reference=reference,
                t_offset=t_offset,
                t_max_diff=t_max_diff,
            )
        if not as_json:
            print_summary(result)
    except _ERRORS as exc:
        _fail(exc)
    n_err = sum(1 for s in result.get("solutions", {}).values() if isinstance(s, dict) and s.get("errors"))
    console.print(
        f"wrote {RunDir(run_dir).evaluation_path}"
        + (f" and {n_err} error series in {RunDir(run_dir).errors_dir}" if n_err else ""),
        highlight=False,
        markup=False,
        soft_wrap=True,
    )
    if as_json:
        _print_json(result)
    else:
        typer.echo(str(RunDir(run_dir).evaluation_path))


# --------------------------------------------------------------------------------------------- singularities
def _evaluated_relations(rd: RunDir) -> Path | None:
    """The relations file ``RUN/evaluation.json`` names, when it is still there."""
    try:
        ev = rd.evaluation
    except _ERRORS:
        return None
    rel = ev.get("relations_file") if isinstance(ev, dict) else None
    return Path(rel) if isinstance(rel, str) and Path(rel).is_file() else None


@app.command()
def singularities(
    run_dir: Path = typer.Argument(..., help="A run directory."),
    score: bool = typer.Option(
        False,
        "--score",
        help="Score against the testbed's event log (simulated runs) or, with --relations, the "
        "meta-data detector against the relations' singular spans.",
    ),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Also draw RUN/figures/singularities_*.png."),
    relations: Path | None = typer.Option(
        None,
        "--relations",
        help="A relations file: the reference when the run has no ground truth (default: the one the run was "
        "evaluated with).",
    ),
    details: bool = typer.Option(
        False, "--details", help="Also list the per-solution singularities under the incidents."
    ),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Identify performance singularities (reference and meta-data detectors), grouped into incidents; writes
    RUN/singularities.json. A run with a ground truth that has not been evaluated is evaluated first (`navscope
    evaluate RUN`, said on the terminal): the report and the figures show both."""
    try:
        from navscope.cli.present import ProgressBars, print_singularities
        from navscope.evaluate import evaluate_run
        from navscope.singularity.detect import detect_run_data
        from navscope.viz.singularities import SingularityFigures

        rd = RunDir(run_dir)
        if rd.is_run() and rd.trajectory_path("ground-truth").is_file() and not rd.evaluation_path.is_file():
            _say(f"the run has a ground truth and no evaluation: evaluating it first (`navscope evaluate {run_dir}`)")
            with console.status("evaluating every solution", spinner="dots"):
                evaluate_run(rd)
        if relations is None:  # the relations the run was evaluated with: given once, to evaluate
            relations = _evaluated_relations(rd)
            if relations is not None:
                _say(f"relations: {relations} (from {rd.evaluation_path})")
        # the figures start with the detectors (on the other core): the one that needs no singularity at once
        drawing = SingularityFigures(load_run(rd), workers=0) if figures else nullcontext()
        with drawing:
            with ProgressBars(console, prefix="singularities: ", transient=True) as bars:
                result, rd = detect_run_data(rd, score=score, relations=relations, progress=bars)
            if not as_json:
                print_singularities(result, details=details)
            wrote = [str(rd.singularities_path)]
            if isinstance(drawing, SingularityFigures):
                with console.status("drawing the singularity figures", spinner="dots"):
                    wrote += [str(p) for p in drawing.finish(result)]
    except _ERRORS as exc:
        _fail(exc)
    console.print(
        "wrote " + ", ".join(wrote) + ("" if as_json else " (times above in seconds since the first scan)"),
        highlight=False,
        markup=False,
        soft_wrap=True,
    )
    if as_json:
        _print_json(result.to_dict())


@app.command()
def analyze(
    dataset: Path = typer.Argument(..., help="A dataset or a run directory."),
    at: list[float] | None = typer.Option(None, "--at", metavar="T", help="Time(s) of the scan pair(s) to analyse."),
    variants: str | None = typer.Option(
        None,
        "--variants",
        "--solutions",
        help="Comma-separated VO solutions or variants, named as in `run --solutions` (vo-plicp-at or plicp-at; "
        "default: all).",
    ),
    out: Path | None = typer.Option(None, "--out", help="Where to write figures and tables."),
    guess: str = typer.Option(
        "robust",
        "--guess",
        help="Initial guess of every variant, named as in `run --guess-policy`: robust (the default, as in run: on a "
        "pair alone the encoder's increment, there being no previous match to check it against), encoder, none "
        "(zero motion), or truth (the ground-truth increment). constant-velocity needs the previous match and "
        "is refused here.",
    ),
    dmax: float | None = typer.Option(
        None, "--dmax", help="Static threshold (m) of the *-dist variants (default: their configured one)."
    ),
    topic: list[str] = typer.Option(
        [], "--topic", metavar="STREAM=TOPIC", help="STREAM=TOPIC or a bare topic, to choose the dataset's topics."
    ),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Per-iteration analysis of chosen scan pairs: correspondences and convergence of every variant."""
    try:
        import math

        from navscope.errors import ConfigError, InputError
        from navscope.io import parse_topic_options
        from navscope.singularity.analyze import analyze as _analyze

        for v in at or []:
            if not math.isfinite(v):
                raise ConfigError(f"--at {v}: not a finite number; give the time of a scan pair in seconds")
        names = {"robust": "encoder", "encoder": "encoder", "none": "zero", "zero": "zero", "truth": "truth"}
        if guess == "constant-velocity":
            raise InputError(
                "analyze --guess constant-velocity: a scan pair on its own has no previous match to "
                "extrapolate; use encoder, none or truth"
            )
        if guess not in names:
            raise InputError(f"analyze --guess {guess!r}: expected robust, encoder, none or truth")
        with console.status("matching the scan pair(s) with every variant", spinner="dots"):
            path = _analyze(
                dataset,
                at=at,
                variants=variants,
                out=out,
                guess=names[guess],
                params=({"dmax": dmax} if dmax is not None else None),
                topics=parse_topic_options(topic) if topic else None,
            )
        import json

        from navscope.cli.present import print_analysis

        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
        if as_json:
            _print_json(summary)
        else:
            print_analysis(summary)
    except _ERRORS as exc:
        _fail(exc)
    if as_json:
        return
    console.print(
        "(the study's observation: with the adaptive threshold, *-at, the valid correspondences fall over "
        "the iterations; with a static one, *-dist, they rise when the initial error is comparable to Dmax)",
        highlight=False,
        markup=False,
        soft_wrap=True,
    )
    _say(f"wrote the per-iteration tables and figures in {path}")
    typer.echo(str(path))


@app.command("test")
def test_spec(
    spec: Path = typer.Argument(..., help="A test specification (YAML)."),
    out: Path | None = typer.Option(None, "--out", help="Where to keep the runs."),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """Run a test specification (simulate, run, detect) and report pass or fail with the exit code."""
    try:
        from navscope.cli.present import print_spec
        from navscope.run.spec import run_spec

        with console.status(f"running the scenarios of {spec} (simulate, run, detect)", spinner="dots"):
            outcome = run_spec(spec, out=out)
        if as_json:
            _print_json(
                {
                    "name": outcome.name,
                    "ok": outcome.ok,
                    "expectations": [
                        {"scenario": sc, "expectation": ex, "holds": bool(h), "found": fd}
                        for sc, ex, h, fd in outcome.rows
                    ],
                }
            )
        else:
            print_spec(outcome)
        ok = outcome.ok
    except _ERRORS as exc:
        _fail(exc)
    _say(f"kept the runs in {out}" if out is not None else "the runs were temporary (--out DIR keeps them)")
    raise typer.Exit(0 if ok else 1)


# --------------------------------------------------------------------------------------------- report, demo
@app.command()
def report(
    run_dir: Path = typer.Argument(..., help="A run directory."),
    figures: bool = typer.Option(
        True, "--figures/--no-figures", help="Draw every figure of the run first (RUN/figures/*.png), as the demo does."
    ),
    fmt: str = typer.Option(
        "png",
        "--format",
        metavar="FORMATS",
        help="The figures' formats, comma-separated: png, svg, pdf (e.g. png,svg).",
    ),
    dpi: int = typer.Option(110, "--dpi", help="Resolution of the raster figures (dots per inch, 30-1200)."),
    open_page: bool = typer.Option(False, "--open", help="Open the page in the default browser when it is written."),
) -> None:
    """Write RUN/report.html: the answer at a glance (where, when and why each solution broke), then metrics,
    maps, errors, incidents with drill-downs, a timeline and every figure, in one self-contained page."""
    try:
        from navscope.cli.present import ProgressBars
        from navscope.report import build_report
        from navscope.viz.output import figure_output

        output = figure_output(fmt, dpi)
        with ProgressBars(console, prefix="report: ", units={"drill-downs": "pairs"}) as bars:
            path = build_report(run_dir, figures=figures, progress=bars, output=output)
    except _ERRORS as exc:
        _fail(exc)
    fig_dir = RunDir(run_dir).figures_dir
    n_fig = len({p.stem for f in output.formats for p in fig_dir.glob(f"*.{f}")})
    console.print(
        f"wrote {path} (open it in a browser) and {n_fig} figures ({', '.join(output.formats)}) in {fig_dir}",
        highlight=False,
        markup=False,
        soft_wrap=True,
    )
    typer.echo(str(path))
    if open_page:
        import webbrowser

        if not webbrowser.open(Path(path).resolve().as_uri()):
            _say(f"no browser could be started here; open {Path(path).resolve()} yourself")


@app.command()
def demo(
    out: Path = typer.Option(Path("navscope-demo"), "--out", help="Output folder."),
    duration: float | None = typer.Option(None, "--duration", help="Simulated seconds (default: the whole route)."),
    seed: int = typer.Option(DEFAULT_SEED, "--seed", help="Random seed."),
    as_json: bool = typer.Option(False, "--json", help=JSON_HELP),
) -> None:
    """The whole pipeline on the built-in world dm-mapping: simulate, run, evaluate, singularities, figures, report."""
    try:
        from navscope.cli.present import ProgressBars, print_incidents, print_summary
        from navscope.report.incidents import incidents_of
        from navscope.run.demo import WORLD, run_demo

        what = {
            "simulate": f"simulating {WORLD} (seed {seed}, "
            + (f"{duration:g} s)" if duration is not None else "the whole route)"),
            "run": "running the navigation solutions",
            "evaluate": "evaluating against ground truth",
            "singularities": "identifying performance singularities (both detectors over every solution)",
            "figures": "drawing the figures",
            "report": "writing the report",
        }

        with ProgressBars(console, units={"simulate": "s"}) as bars:

            def stage(name: str, i: int, n: int) -> None:
                # each stage's bars under its line; the detectors' stages are named like solutions (ground-truth)
                bars.section()
                _say(f"{i}/{n} {what[name]}")
                bars.prefix = "singularities: " if name == "singularities" else ""

            res = run_demo(out, duration=duration, seed=seed, progress=bars, on_stage=stage)
        run_dir = res["run"]
        t0 = res["rundir"].run.get("t0_s") or 0.0
        sing = res["singularities"]
        incidents = incidents_of(sing, t0=float(t0))
        score = dict(sing.score) if sing is not None and sing.score is not None else None
        if not as_json:
            print_summary(res["evaluation"])
            print_incidents(incidents, score=score)
    except _ERRORS as exc:
        _fail(exc)
    if as_json:
        _print_json(
            {
                "evaluation": res["evaluation"],
                "incidents": incidents,
                "score": score,
                "timings_s": res["timings"],
                "paths": {
                    "dataset": str(Path(res["dataset"]).resolve()),
                    "run": str(Path(run_dir).resolve()),
                    "report": str(Path(res["report"]).resolve()),
                    "figures": [str(Path(p).resolve()) for p in res["figures"]],
                },
            }
        )
        return
    steps = res["timings"]
    _say(f"done in {sum(steps.values()):.1f} s (" + ", ".join(f"{k} {v:.1f} s" for k, v in steps.items()) + ")")
    rd = res["rundir"]
    lines = [("dataset", res["dataset"]), ("run directory", run_dir), ("evaluation", rd.evaluation_path)]
    lines += [("figure", p) for p in res["figures"]]
    lines += [("singularities", rd.singularities_path), ("report (open in a browser)", res["report"])]
    for label, p in lines:
        typer.echo(f"{label:>28}: {Path(p).resolve()}")


# --------------------------------------------------------------------------------------------- campaigns
@app.command()
def campaign(
    spec: Path = typer.Argument(..., help="A campaign file (YAML)."),
    out: Path = typer.Option(..., "--out", help="The campaign directory (results.duckdb, runs)."),
    scheduler: str | None = typer.Option(
        None,
        "--scheduler",
        help="A Dask scheduler address, e.g. tcp://HOST:8786 (default: a local cluster); 'serial' = no Dask.",
    ),
    workers: int | None = typer.Option(
        None, "--workers", help="Local workers (default: the number of cores); 0 = serial, in this process."
    ),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run again the trials recorded as failed."),
) -> None:
    """Run many trials (worlds x seeds x sweeps) on Dask, with a results database that survives crashes.

    Running again with the same --out resumes: only the trials missing from DIR/results.duckdb are run.
    Exits with code 1, naming them, when trials failed (every finished trial's results are kept).
    """
    from rich.text import Text

    try:
        from navscope.campaign import run_campaign
        from navscope.cli.present import CampaignBar

        with CampaignBar(console) as bar:
            s = run_campaign(spec, out, scheduler=scheduler, workers=workers, progress=bar, retry_failed=retry_failed)
    except _ERRORS as exc:
        _fail(exc)
    console.print(
        f"{s.run} trial(s) run ({s.ok} ok, {s.failed} failed), {s.skipped} already done, "
        f"{s.trials_per_minute:.1f} trials/min on {s.n_workers} worker(s) [{s.mode}]",
        highlight=False,
        markup=False,
    )
    for w in s.warnings:
        console.print(Text.assemble(("warning:", "yellow"), " ", str(w)), highlight=False)
    typer.echo(str(s.database))
    if s.ok_overall:
        return
    shown = 20
    for f in s.failures[:shown]:
        where = f"{f['world']}, seed {f['seed']}" + "".join(f", {k}={v}" for k, v in sorted(f["params"].items()))
        console.print(
            Text.assemble(
                ("failed:", "bold red"), f" trial {f['trial_id']} ({where}) {', '.join(f['solutions'])}: {f['error']}"
            ),
            highlight=False,
            soft_wrap=True,
        )
    if len(s.failures) > shown:
        _say(f"... and {len(s.failures) - shown} more failed trials")
    if s.failed_earlier:
        ids = [f["trial_id"] for f in s.failed_earlier]
        _say(
            f"{len(ids)} trial(s) recorded as failed earlier and not run again: "
            + ", ".join(ids[:shown])
            + (" ..." if len(ids) > shown else "")
        )
    _say(
        f"the finished trials' results are in {s.database}; run again with --retry-failed to retry the failed ones "
        "(their errors and tracebacks are in the results table, status 'failed')"
    )
    raise typer.Exit(1)


@app.command("campaign-report")
def campaign_report(
    campaign_dir: Path = typer.Argument(
        ..., metavar="DIR", help="A campaign directory (`navscope campaign --out DIR`)."
    ),
    run_reports: int = typer.Option(
        5, "--run-reports", help="Also build the run report of the N worst trials (0: none)."
    ),
) -> None:
    """Tables and figures across the trials of a campaign: DIR/report.html and DIR/figures/*.png.

    Metric distributions per solution, failure and singularity rates against each swept parameter (the
    performance envelope) and the worst trials with links to their run directories.
    """
    try:
        from navscope.campaign.report import build_campaign_report

        path = build_campaign_report(campaign_dir, run_reports=run_reports)
    except _ERRORS as exc:
        _fail(exc)
    typer.echo(str(path))


# --------------------------------------------------------------------------------------------- Foxglove
@app.command()
def export(
    run_dir: Path = typer.Argument(..., help="A run directory."),
    foxglove: Path = typer.Option(..., "--foxglove", help="The MCAP file to write (OUT.layout.json goes beside it)."),
) -> None:
    """Write a run as one MCAP of Foxglove messages, with a Foxglove layout beside it.

    Scans, every solution's pose, path and error series, the cumulative sensor maps, the incidents and the
    testbed's events on one timeline; open OUT.mcap in Foxglove and import OUT.layout.json as its layout."""
    try:
        from navscope.cli.present import ProgressBars
        from navscope.foxglove import export_foxglove

        with ProgressBars(console, prefix="export: ", transient=True) as bars:
            res = export_foxglove(run_dir, foxglove, progress=bars)
    except NavscopeError as exc:
        _fail(exc)
    console.print(
        f"{sum(res.counts.values())} messages on {len(res.counts)} topics, "
        f"{res.t_range[0]:.3f}-{res.t_range[1]:.3f} s; layout: {res.layout}",
        highlight=False,
        markup=False,
    )
    typer.echo(str(res.mcap))


@app.command()
def view(
    run_dir: Path = typer.Argument(..., help="A run directory."),
    port: int = typer.Option(8765, "--port", help="The port (0: any free port)."),
    rate: float = typer.Option(1.0, "--rate", help="Playback speed, as a multiple of the data's own speed."),
    host: str = typer.Option(
        "127.0.0.1",
        "--host",
        help="The address to listen on (default this machine only; 0.0.0.0: every network the machine is on).",
    ),
) -> None:
    """Serve a run live for Foxglove's "Open connection" (ws://localhost:PORT) until Ctrl-C.

    The same topics as `navscope export`, played in time order from the first subscription; play, pause,
    speed and seek from the app. Browser pages of other origins than the Foxglove app, file: pages and
    localhost are refused."""
    try:
        from navscope.foxglove import LiveServer, serve_run

        def started(srv: LiveServer) -> None:
            if host not in ("127.0.0.1", "localhost", "::1"):
                _say(
                    f"listening on {host}: any program that can reach this machine on port {srv.port} can read "
                    "the run (browsers are held to the allowed origins, other programs are not)"
                )
            _say(
                f"serving {run_dir} on ws://{host}:{srv.port} ({len(srv.streams)} topics, rate {rate:g}); "
                'open it in Foxglove with "Open connection"; Ctrl-C ends'
            )

        sent = serve_run(run_dir, host=host, port=port, rate=rate, on_start=started)
    except NavscopeError as exc:
        _fail(exc)
    console.print(f"stopped after {sent} messages", highlight=False, markup=False)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        console.print("interrupted")
        sys.exit(130)
