"""The ``quadgait`` command line: parses, calls the library, prints.

Bad input exits with code 2 and one line on stderr (``quadgait: error: ...``), no traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click

from quadgait import _choices
from quadgait._version import __version__
from quadgait.config import DEFAULTS, default_window
from quadgait.errors import QuadgaitError

LEG_NAMES = _choices.LEGS  # = quadgait.body.LEGS, quadgait.analysis.gait.LEGS
# The options' choices come from quadgait._choices (light: --help answers without importing JAX), where
# quadgait.engines.simulate, .cpg, .gait and .sweep take them from.
ENGINE_CHOICES = tuple(_choices.ENGINES)  # = quadgait.engines.simulate.ENGINES' keys
ENGINE_HELP = ("Physics engine: mjx (MuJoCo MJX, JAX float32, fused and vmapped; fastest on a GPU) or mujoco "
               "(MuJoCo C float64 in parallel threads; faster on a CPU).")
SWING_RULE_CHOICES = _choices.SWING_RULES  # = quadgait.model.cpg.SWING_RULES
SWING_RULE_HELP = ("Which CPG output picks swing: flexor_over_extensor (y_f > y_e, docs/model.md, reading 3) or "
                   "flexor_active (y_f > 0).")
GAIT_SOURCE_CHOICES = _choices.GAIT_SOURCES  # = quadgait.analysis.gait.GAIT_SOURCES
GAIT_SOURCE_HELP = ("Which gait colours the plot: footfall (from the foot contacts) or cpg (the CPG's own stance "
                    "phases, the neural gait).")
LOAD_SIGNAL_CHOICES = tuple(_choices.LOAD_SIGNALS)  # = quadgait.engines.simulate.LOAD_SIGNALS' keys
START_CHOICES = _choices.CPG_STARTS  # = quadgait.engines.common.CPG_STARTS
SAMPLING_CHOICES = _choices.SAMPLINGS  # = quadgait.workflows.sweep.SAMPLINGS
METHOD_CHOICES = _choices.SEARCH_METHODS  # = quadgait.workflows.search.METHODS
AGGREGATE_CHOICES = _choices.SEARCH_AGGREGATES
CAMERA_CHOICES = _choices.CAMERA_NAMES  # = quadgait.viz.render.CAMERAS' keys


def _fail(message: str) -> None:
    click.echo(f"quadgait: error: {message}", err=True)
    sys.exit(2)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="quadgait")
def cli() -> None:
    """quadgait: batch gait explorer for the Fukuoka-Habu-Fukui (2015) quadruped."""


_Values = tuple[dict[str, float], dict[str, float]]  # (model values by field name, body values)


def _stack(*layers: _Values) -> _Values:
    """Layers of (model, body) values merged, each over the ones before it (a later value wins)."""
    model: dict[str, float] = {}
    body: dict[str, float] = {}
    for layer_model, layer_body in layers:
        model.update(layer_model)
        body.update(layer_body)
    return model, body


def _cli_values(assignments: tuple[str, ...], params_file: str | None, *under: _Values) -> _Values:
    """The fixed values of every command: ``under`` (a sweep file's), then the ``--params`` file, then ``--set``.

    Read (and refused) in that order; model and body values apart, in the order they came.
    """
    from quadgait.inputs.paramfile import read_params

    layers = list(under)
    if params_file is not None:
        layers.append(read_params(params_file))
    layers.append(_split_assignments(assignments))
    return _stack(*layers)


def _default_window(duration: float) -> float:
    """The analysed window when --window is not given (:func:`quadgait.config.default_window`)."""
    return default_window(duration)


def _config(duration: float, window: float | None, **settings: Any):
    from quadgait.engines.simulate import SimConfig

    if window is None:
        window = _default_window(duration)
    return SimConfig(duration=duration, record_window=window, **{k: v for k, v in settings.items() if v is not None})


@cli.command()
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE",
              help="Override a parameter (readable name or paper symbol), e.g. --set k2=0.05. Repeatable.")
@click.option("--params", "params_file", metavar="FILE.toml", help="Parameter file ([params] and [body] tables).")
@click.option("--duration", type=float, default=DEFAULTS.duration, show_default=True, help="Simulated seconds.")
@click.option("--window", type=float, default=None, help=f"Final seconds analysed [default: min({DEFAULTS.record_window:g}, duration/2)].")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random CPG start.")
@click.option("--start", type=click.Choice(START_CHOICES), default=DEFAULTS.start, show_default=True,
              help="CPG start state.")
@click.option("--dt", type=float, default=None, help="Time step in s [default: the model's, 0.001].")
@click.option("--load-signal", type=click.Choice(LOAD_SIGNAL_CHOICES), default=DEFAULTS.load_signal,
              show_default=True, help="Leg load fed back to the flexor (docs/model.md, reading 5).")
@click.option("--swing-rule", type=click.Choice(SWING_RULE_CHOICES), default=DEFAULTS.swing_rule, show_default=True,
              help=SWING_RULE_HELP)
@click.option("--model", "model_file", metavar="FILE.xml", default=None, help="MJCF model [default: bundled].")
@click.option("--speed", "speed_command", type=float, default=None,
              help="Speed command in m/s: the seven speed parameters from the speed schedule.")
@click.option("--schedule", "schedule_file", metavar="FILE.toml", default=None,
              help="Speed schedule for --speed [the bundled speed_schedule.toml].")
@click.option("--engine", type=click.Choice(ENGINE_CHOICES), default=DEFAULTS.engine, show_default=True, help=ENGINE_HELP)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--plot", "plot_file", metavar="FILE.png", default=None,
              help="Write the gait diagram (footfalls over the CPG's stance phases).")
def run(assignments, params_file, duration, window, seed, start, dt, load_signal, swing_rule, model_file, speed_command,
        schedule_file, engine, as_json, plot_file) -> None:
    """Simulate one parameter set (Table 1 by default) and report its gait."""
    from quadgait import body as body_mod
    from quadgait.analysis.summary import provenance, summarize
    from quadgait.cache import enable_compilation_cache
    from quadgait.engines.simulate import simulate
    from quadgait.model.params import TABLE1, from_mapping

    overrides, body_values = _cli_values(assignments, params_file)
    if speed_command is not None:  # under them: the speed parameters, and the body the schedule was found on
        overrides, body_values = _stack(_schedule_params(speed_command, schedule_file, overrides),
                                        (overrides, body_values))
    params = from_mapping(overrides, TABLE1)
    base = body_mod.load(model_file) if model_file else body_mod.default_body()
    config = _config(duration, window, start=start, dt=dt, load_signal=load_signal, engine=engine,
                     swing_rule=swing_rule).validate(base)
    if seed < 0 or seed >= 2**32:
        raise QuadgaitError(f"--seed must be in [0, 2**32), got {seed}")
    if plot_file is not None:
        _check_writable(Path(plot_file))
    target = body_mod.variants([body_values], base) if body_values else base
    enable_compilation_cache()
    rollout = simulate(params, seeds=seed, body=target, config=config)
    row = summarize(rollout, base)[0]
    row["overrides"] = overrides
    if speed_command is not None:
        row["speed_command"] = speed_command
    row["wall_s"] = round(rollout.wall_time, 3)
    row["env_steps_per_s"] = round(rollout.env_steps / rollout.wall_time, 1)
    row["provenance"] = provenance(base, config)
    if plot_file is not None:
        from quadgait.viz import plot

        rec = rollout.recording
        plot.gait_diagram(rec.contact[0], rollout.record_dt, analysis_row=_analysis_row(row),
                          path=plot_file, t0=rollout.record_start, swing=rec.swing[0])
        row["plot"] = plot_file
    if as_json:
        click.echo(json.dumps(row))
    else:
        click.echo(_human(row, overrides, config))


@cli.command()
@click.option("--schedule", "schedule_file", metavar="FILE.toml", default=None,
              help="Speed schedule (and its [body]) to check [the bundled speed_schedule.toml].")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE",
              help="k2 (the one gain for all speeds, K), another non-speed parameter or a body value. Repeatable.")
@click.option("--params", "params_file", metavar="FILE.toml", help="Values from a parameter file ([params], [body]).")
@click.option("--commands", type=int, default=8, show_default=True,
              help="Speed commands evenly over the schedule's range (the 1.1 m/s knot is added).")
@click.option("--starts", type=int, default=2, show_default=True, help="CPG starts per command and k2.")
@click.option("--walk-commands", type=int, default=2, show_default=True, help="Slowest commands that must walk.")
@click.option("--fast-commands", type=int, default=2, show_default=True,
              help="Fastest commands that must canter or gallop.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the CPG starts.")
@click.option("--duration", type=float, default=12.0, show_default=True, help="Simulated seconds per run.")
@click.option("--window", type=float, default=8.0, show_default=True, help="Final seconds analysed.")
@click.option("--engine", type=click.Choice(ENGINE_CHOICES), default="mujoco", show_default=True, help=ENGINE_HELP)
@click.option("--model", "model_file", metavar="FILE.xml", default=None, help="MJCF model [default: bundled].")
@click.option("--json", "as_json", is_flag=True, help="Print the constraint row as one JSON object.")
@click.option("--out", "out_file", metavar="RUNS.parquet", default=None, help="Also write every run's row here.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def headline(schedule_file, assignments, params_file, commands, starts, walk_commands, fast_commands, seed, duration,
             window, engine, model_file, as_json, out_file, quiet) -> None:
    """Check the paper's whole headline on a body, a schedule and one k2 (per-constraint breakdown).

    Runs the schedule at --commands commands with k2 = K (--set k2=K, else the [params] of the schedule
    file, else Table 1's 0.08)
    and with k2 = 0, from --starts CPG starts each, and Table 1 itself; prints each command's
    footfall gaits and each constraint of quadgait.workflows.headline.CONSTRAINTS with its value and
    whether it is met. Exit code 0 either way.
    """
    from tqdm import tqdm

    from quadgait.analysis.summary import provenance
    from quadgait.inputs.schedule import default_schedule, load_schedule
    from quadgait.workflows import headline as hl

    spec = hl.Headline(commands=commands, starts=starts, walk_commands=walk_commands,
                       fast_commands=fast_commands).validate()
    model_values, body_values = _cli_values(assignments, params_file)
    schedule = load_schedule(schedule_file) if schedule_file else default_schedule()
    clash = sorted(set(model_values) & set(schedule.values))
    if clash:
        raise QuadgaitError(f"{clash[0]} is set by the speed schedule; do not also --set it")
    if out_file is not None and not out_file.endswith(".parquet"):
        raise QuadgaitError(f"--out {out_file!r} must end in .parquet")
    from quadgait import body as body_mod
    from quadgait.engines.simulate import SimConfig

    base = body_mod.load(model_file) if model_file else body_mod.default_body()
    config = SimConfig(duration=duration, record_window=window, engine=engine).validate(base)
    bar = tqdm(total=spec.runs_per_candidate(schedule), unit="run", disable=quiet, file=sys.stderr, desc="headline",
               dynamic_ncols=True)
    runs, row = hl.check(schedule, model_values, body_values, spec, seed=seed, duration=duration, window=window,
                         engine=engine, model_file=model_file, on_chunk=bar.update)
    bar.close()
    if out_file is not None:
        runs.to_parquet(out_file, index=False)
    if as_json:
        doc = {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}
        doc["provenance"] = provenance(base, config)
        click.echo(json.dumps(doc))
        return
    k2 = {**dict(schedule.params), **model_values}.get("load_feedback_gain", None)
    from quadgait.model.params import TABLE1

    click.echo(f"quadgait {__version__}: headline of {schedule.source} ({'its [body]' if schedule.body else 'the bundled body'}"
               f"{', with ' + ', '.join(f'{k}={v:g}' for k, v in body_values.items()) if body_values else ''}); "
               f"K = {TABLE1.load_feedback_gain if k2 is None else k2:g}; {starts} start{'s' if starts != 1 else ''}, seed {seed}, engine {engine}, "
               f"{duration:g} s, last {window:g} s analysed")
    click.echo(hl.breakdown(runs, spec))


@cli.command()
@click.option("--axis", "axis_texts", multiple=True, metavar="NAME=LO:HI:N|V1,V2,...",
              help="A swept parameter (model or body), e.g. --axis k2=0:0.12:13 or --axis s=1.4,1.6. Repeatable.")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE", help="A fixed override. Repeatable.")
@click.option("--params", "params_file", metavar="FILE.toml", help="Fixed overrides from a parameter file.")
@click.option("--file", "sweep_file", metavar="SWEEP.toml", help="A sweep file with the same settings.")
@click.option("--out", "out_dir", metavar="DIR", help="Output directory (Parquet chunks + manifest).")
@click.option("--duration", type=float, help=f"Simulated seconds per set [{DEFAULTS.duration:g}].")
@click.option("--window", type=float, help=f"Final seconds analysed [min({DEFAULTS.record_window:g}, duration/2)].")
@click.option("--interval", type=float, help=f"Recording interval in s [{DEFAULTS.record_interval:g}].")
@click.option("--samples", type=int, help="Number of sampled sets (with --sampling random or lhs).")
@click.option("--sampling", type=click.Choice(SAMPLING_CHOICES), help="Full grid, or random / Latin-hypercube samples [grid].")
@click.option("--seed", type=int, help="Seed of the sampling and of the CPG starts [0].")
@click.option("--replicates", type=int, help="CPG start seeds per parameter combination [1].")
@click.option("--chunk", type=int, help="Sets per batch (one compile serves all chunks) [from the number of sets].")
@click.option("--start", type=click.Choice(START_CHOICES), help=f"CPG start state [{DEFAULTS.start}].")
@click.option("--load-signal", type=click.Choice(LOAD_SIGNAL_CHOICES), help=f"Load fed back to the flexor [{DEFAULTS.load_signal}].")
@click.option("--swing-rule", type=click.Choice(SWING_RULE_CHOICES), help=SWING_RULE_HELP + f" [{DEFAULTS.swing_rule}]")
@click.option("--dt", type=float, help="Time step in s [the model's, 0.001].")
@click.option("--engine", type=click.Choice(ENGINE_CHOICES), help=ENGINE_HELP + f" [{DEFAULTS.engine}]")
@click.option("--model", "model_file", metavar="FILE.xml", help="MJCF model [bundled].")
@click.option("--schedule", metavar="FILE.toml", help="Speed schedule for a speed axis [the bundled speed_schedule.toml].")
@click.option("--overwrite", is_flag=True, help="Replace a different sweep in --out.")
@click.option("--ray", "ray_address", metavar="ADDRESS", default=None,
              help="Run the chunks as Ray tasks: 'local' starts Ray here, else a cluster address ('auto', host:port).")
@click.option("--no-plot", is_flag=True, help="Do not write the heatmap / profile at the end.")
@click.option("--objective", default=None,
              help="Also rank the sets by a search objective (lower is better), e.g. pattern:canter or "
                   "speed:1.5+regular, and print the best five.")
@click.option("--gait-source", type=click.Choice(GAIT_SOURCE_CHOICES), default="footfall", show_default=True,
              help="Which gait the --objective reads.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def sweep(axis_texts, assignments, params_file, sweep_file, out_dir, overwrite, ray_address, no_plot, objective,
          gait_source, quiet, model_file, **options) -> None:
    """Run (or resume) a batched parameter sweep into --out; a heatmap at the end."""
    spec = _sweep_spec(axis_texts, assignments, params_file, sweep_file, model_file, options)
    if out_dir is None:
        raise QuadgaitError("--out DIR is required")
    if objective is not None:
        from quadgait.workflows.search import parse_objective

        parse_objective(objective)  # a bad objective is refused before anything runs
    map_chunks = None
    if ray_address is not None:
        from quadgait.workflows.distributed import ray_map_chunks

        map_chunks = ray_map_chunks(ray_address)
    table = _run_sweep_cli(spec, Path(out_dir), overwrite=overwrite, plot=not no_plot, quiet=quiet,
                           map_chunks=map_chunks)
    if objective is not None:
        _print_ranking(table, spec, objective, gait_source)


@cli.command()
@click.option("--speed", "speed_text", metavar="LO:HI|V",
              help="Speed command range of the ramp in m/s (up from LO to HI, then back), or one speed.")
@click.option("--ramp-time", type=float, default=40.0, show_default=True, help="Seconds of each ramp (up, down).")
@click.option("--hold", type=float, default=5.0, show_default=True,
              help="Seconds held at the start, at the top and at the end.")
@click.option("--profile", "profile_text", metavar="T:V,T:V,...",
              help="An explicit speed profile instead: knots of time (s) and command (m/s), linear between.")
@click.option("--ramp", "param_ramps", multiple=True, metavar="NAME=A:B",
              help="Also ramp a model parameter: A at the low end, B at the high end (e.g. k2=0:0.16). Repeatable.")
@click.option("--axis", "axis_texts", multiple=True, metavar="NAME=LO:HI:N|V1,V2,...",
              help="One ramp per value: any model or body parameter, or ramp_time, hold, speed_low, speed_high.")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE", help="A fixed override. Repeatable.")
@click.option("--params", "params_file", metavar="FILE.toml", help="Fixed overrides from a parameter file.")
@click.option("--replicates", type=int, default=1, show_default=True, help="CPG starts per ramp.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the CPG starts.")
@click.option("--window-length", type=float, default=None, help="Analysis window in s [2.0].")
@click.option("--hop", type=float, default=None, help="Seconds between analysis windows [0.5].")
@click.option("--persist", type=int, default=None, help="Windows a new gait must hold to count as a transition [3].")
@click.option("--start", type=click.Choice(START_CHOICES), default=DEFAULTS.start, show_default=True, help="CPG start state.")
@click.option("--load-signal", type=click.Choice(LOAD_SIGNAL_CHOICES), default=DEFAULTS.load_signal, show_default=True,
              help="Load fed back to the flexor.")
@click.option("--swing-rule", type=click.Choice(SWING_RULE_CHOICES), default=DEFAULTS.swing_rule,
              show_default=True, help=SWING_RULE_HELP)
@click.option("--engine", type=click.Choice(ENGINE_CHOICES), default=DEFAULTS.engine, show_default=True, help=ENGINE_HELP)
@click.option("--schedule", metavar="FILE.toml", help="Speed schedule [the bundled speed_schedule.toml].")
@click.option("--model", "model_file", metavar="FILE.xml", help="MJCF model [bundled].")
@click.option("--chunk", type=int, default=None, help="Ramps per batch [8].")
@click.option("--out", "out_dir", required=True, metavar="DIR", help="Output directory.")
@click.option("--overwrite", is_flag=True, help="Replace a different ramp in --out.")
@click.option("--json", "as_json", is_flag=True, help="Print the transitions as JSON lines.")
@click.option("--no-plot", is_flag=True, help="Do not draw the ribbon figure.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def ramp(speed_text, ramp_time, hold, profile_text, param_ramps, axis_texts, assignments, params_file, replicates,
         seed, window_length, hop, persist, start, load_signal, swing_rule, engine, schedule, model_file, chunk,
         out_dir, overwrite, as_json, no_plot, quiet) -> None:
    """Speed ramps up and down: the gaits a ramping model goes through and where they change (hysteresis)."""
    from quadgait.analysis import windows as win
    from quadgait.model.params import resolve_name
    from quadgait.workflows import ramp as rp
    from quadgait.workflows import sweep as sw

    knots: tuple[tuple[float, float], ...] = ()
    if profile_text:
        if speed_text:
            raise QuadgaitError("give --speed or --profile, not both")
        knots = tuple(_pair(k, "--profile knot", "T:V") for k in profile_text.split(",") if k.strip())
        low = high = 0.0
    elif speed_text:
        low, high = _pair(speed_text, "--speed", "LO:HI") if ":" in speed_text else (_float(speed_text, "--speed"),) * 2
    else:
        raise QuadgaitError("--speed LO:HI (or --profile) is required")
    ramps = []
    for text in param_ramps:
        name, sep, rng = text.partition("=")
        if not sep:
            raise QuadgaitError(f"--ramp {text!r}: expected NAME=A:B")
        a, b = _pair(rng, f"--ramp {name}", "A:B")
        ramps.append((resolve_name(name.strip()), a, b))
    settings = rp.RampSettings(
        speed_low=low, speed_high=high, ramp_time=ramp_time, hold=hold, knots=knots, param_ramps=tuple(ramps),
        window=win.WINDOW_S if window_length is None else window_length, hop=win.HOP_S if hop is None else hop,
        persist=win.PERSIST if persist is None else persist,
    )
    model_over, body_over = _cli_values(assignments, params_file)
    fixed_ramped = sorted(set(model_over) & {r[0] for r in ramps})
    if fixed_ramped:
        raise QuadgaitError(f"{fixed_ramped[0]} is ramped by --ramp; do not also --set it")
    spec = rp.ramp_spec(
        settings, axes=tuple(sw.parse_axis(t) for t in axis_texts), overrides=tuple(sorted(model_over.items())),
        body_overrides=tuple(sorted(body_over.items())), replicates=replicates, seed=seed, start=start,
        load_signal=load_signal, swing_rule=swing_rule, engine=engine, schedule=schedule, model=model_file,
        chunk=chunk,
    )
    _run_ramp_cli(spec, Path(out_dir), overwrite=overwrite, plot=not no_plot, quiet=quiet, as_json=as_json)


def _float(text: str, what: str) -> float:
    from quadgait.parsing import number

    return number(text, what)


def _pair(text: str, what: str, form: str) -> tuple[float, float]:
    from quadgait.parsing import span

    return span(text, f"{what} {text!r}", form, ordered=False)


def _run_ramp_cli(spec, out: Path, *, overwrite: bool, plot: bool, quiet: bool, as_json: bool) -> None:
    """Run a ramp sweep with a progress bar; print its transitions and the hysteresis."""
    from quadgait.workflows import ramp as rp

    report, windows, table = _chunked(lambda on_start, progress: rp.run_ramp(
        spec, out, overwrite=overwrite, on_start=on_start, progress=progress), out, quiet, "ramp", "ramp")
    if plot:
        from quadgait.viz.plot import ramp_ribbons

        (out / "_plots").mkdir(exist_ok=True)
        ramp_ribbons(windows, table, path=out / "_plots" / "ramp.png")
    if as_json:
        for row in table.to_dict(orient="records"):
            click.echo(json.dumps({k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}))
        return
    click.echo(f"ramp: {report.n_sets} ramp(s) of {spec.duration:g} s, {len(windows)} windows of "
               f"{spec.ramp.window:g} s every {spec.ramp.hop:g} s, in {report.wall_s:.1f} s "
               f"({report.chunks_run} chunk(s) run, {report.chunks_skipped} resumed)")
    click.echo(f"transitions (a gait held for {spec.ramp.persist} windows; walks are one family, leads ignored):")
    axes = [a.column for a in spec.axes]
    for set_id, g in windows.groupby("set_id", sort=True):
        first = g.iloc[0]
        label = ", ".join([f"{c}={first[c]:.4g}" for c in axes] + [f"replicate {int(first['replicate'])}"])
        mine = table[table["set_id"] == set_id]
        fell = first["leg_reached"] != "complete"
        text = "; ".join(f"{r['direction']} {r['from']}->{r['to']} at {r['time']:.1f} s, command "
                         f"{r['speed_command']:.2f} m/s, measured {r['speed_mps']:.2f}" for _, r in mine.iterrows())
        end = f" (fell on the way {first['leg_reached']})" if fell else ""
        click.echo(f"  set {set_id} ({label}): {text or 'no transition'}{end}")
    for line in rp.hysteresis_lines(table):
        click.echo(line)
    click.echo(f"windows: {out} (pandas.read_parquet('{out}')); transitions: {out / rp.TRANSITIONS}")
    if plot:
        click.echo(f"plot: {out / '_plots' / 'ramp.png'}")


def _print_ranking(table, spec, objective: str, gait_source: str, top: int = 5) -> None:
    """The sets of a finished sweep's table with the lowest score of a search objective."""
    from quadgait.workflows import search as se

    table = table.copy()
    table["score"] = se.score(table, objective, None, gait_source)
    best = table.nsmallest(top, "score", keep="first")
    axes = [a.column for a in spec.axes]
    gait_col = "gait" if gait_source == "footfall" else "cpg_gait"
    click.echo(f"best by {objective} ({gait_source} gait):")
    for _, r in best.iterrows():
        values = ", ".join(f"{c}={r[c]:.4g}" for c in axes)
        click.echo(f"  score {r['score']:.4g}: {r[gait_col]}, {r['speed_mps']:.2f} m/s, seed {r['seed']}; {values}")


def _split_assignments(assignments: tuple[str, ...]) -> tuple[dict[str, float], dict[str, float]]:
    """``--set`` values split into model parameters (by field name) and body parameters."""
    from quadgait.body import BODY_PARAMETERS
    from quadgait.model.params import parse_assignment, parse_value

    model: dict[str, float] = {}
    body: dict[str, float] = {}
    for text in assignments:
        name, sep, value = text.partition("=")
        if sep and name.strip() in BODY_PARAMETERS:
            body[name.strip()] = parse_value(name.strip(), value.strip())
        else:
            field, v = parse_assignment(text)
            model[field] = v
    return model, body


def _sweep_spec(axis_texts, assignments, params_file, sweep_file, model_file, options):
    from quadgait.workflows import sweep as sw

    settings: dict[str, Any] = {}
    axes: list[Any] = []
    file_model: dict[str, float] = {}
    file_body: dict[str, float] = {}
    if sweep_file:
        settings, axes, file_model, file_body = sw.spec_from_file(sweep_file)
    model_over, body_over = _cli_values(assignments, params_file or None, (file_model, file_body))
    if axis_texts:
        axes = [sw.parse_axis(t) for t in axis_texts]
    settings.update({k: v for k, v in options.items() if v is not None})
    if model_file:
        settings["model"] = model_file
    if "window" not in settings:
        duration = settings.get("duration", 8.0)
        settings["window"] = _default_window(duration)
    return sw.validate_spec(
        sw.SweepSpec(
            axes=tuple(axes),
            overrides=tuple(sorted(model_over.items())),
            body_overrides=tuple(sorted(body_over.items())),
            **settings,
        )
    )


def _chunked(run, out: Path, quiet: bool, unit: str, desc: str):
    """``run(on_start, progress)`` with a progress bar over the sets of a chunked run (sweep or ramp);
    Ctrl-C says how many chunks are saved and exits 130."""
    from tqdm import tqdm

    from quadgait.cache import enable_compilation_cache
    from quadgait.workflows import sweep as sw

    enable_compilation_cache()
    bar: dict[str, Any] = {}

    def on_start(total: int, done: int) -> None:
        if done:
            click.echo(f"resuming: {done} of {total} {unit}s already in {out}", err=True)
        bar["bar"] = tqdm(total=total, initial=done, unit=unit, disable=quiet, file=sys.stderr,
                          dynamic_ncols=True, desc=desc)

    try:
        return run(on_start, lambda n: bar["bar"].update(n))
    except KeyboardInterrupt:
        done = len(sw.finished_chunks(out)) if out.exists() else 0
        click.echo(f"quadgait: interrupted; {done} chunk(s) are saved in {out}: rerun the same command to resume",
                   err=True)
        sys.exit(130)
    finally:
        if "bar" in bar:
            bar["bar"].close()


def _run_sweep_cli(spec, out: Path, *, overwrite: bool, plot: bool, quiet: bool, map_chunks=None):
    """Run a sweep with a progress bar, print its summary and plots; returns the result table."""
    from quadgait.workflows import sweep as sw

    report = _chunked(lambda on_start, progress: sw.run_sweep(
        spec, out, overwrite=overwrite, on_start=on_start, progress=progress, map_chunks=map_chunks),
        out, quiet, "set", "sweep")
    table = sw.read_sweep(out)
    counts = table["gait"].value_counts()
    if report.chunks_run:
        click.echo(
            f"sweep: {report.sets_run} sets run in {report.wall_s:.1f} s: {report.sets_per_s:.2f} sets/s, "
            f"{report.env_steps_per_s:,.0f} env-steps/s (first compile included; "
            f"{report.chunks_run} chunk(s) run, {report.chunks_skipped} resumed)"
        )
    else:
        click.echo(f"sweep: nothing to run: all {report.n_sets} sets are in {out} "
                   f"(0 chunk(s) run, {report.chunks_skipped} resumed)")
    click.echo("gaits: " + ", ".join(f"{g} {n}" for g, n in counts.items()))
    if "cpg_gait" in table:
        neural = table["cpg_gait"].value_counts()
        click.echo("CPG gaits (from the CPG's stance phases): " + ", ".join(f"{g} {n}" for g, n in neural.items())
                   + f"; the two agree for {int(table['gaits_agree'].sum())} of {len(table)}")
    if "gait_quality" in table:
        quality = table.loc[table["gait_quality"] != "", "gait_quality"].value_counts()
        click.echo("footfall quality: " + ", ".join(f"{q} {n}" for q, n in quality.items()))
    click.echo(f"table: {out} ({len(table)} rows; pandas.read_parquet('{out}'))")
    if plot:
        for path in _sweep_plots(spec, table, out):
            click.echo(f"plot: {path}")
    return table


def _sweep_plots(spec, table, out: Path) -> list[Path]:
    from quadgait.viz import heatmap
    from quadgait.workflows.sweep import PLOTS, varied_axes

    varied = varied_axes(spec)
    written: list[Path] = []
    if len(varied) == 1:
        written.append(out / PLOTS / f"profile_{varied[0]}.png")
        heatmap.profile(table, varied[0], path=written[-1])
    elif len(varied) >= 2:
        x, y = varied[0], varied[1]
        facet = varied[2] if len(varied) == 3 else None
        for source in GAIT_SOURCE_CHOICES if "cpg_gait" in table else ("footfall",):
            suffix = "" if source == "footfall" else f"_{source}"
            written.append(out / PLOTS / f"heatmap_{x}_{y}{suffix}.png")
            heatmap.heatmap(table, x, y, facet=facet, path=written[-1], gait_source=source)
    return written


@cli.command()
@click.option("--out", "out_dir", default="quadgait-demo", show_default=True, metavar="DIR",
              help="Output directory.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--engine", type=click.Choice(ENGINE_CHOICES), default=DEFAULTS.engine, show_default=True, help=ENGINE_HELP)
def demo(out_dir, quiet, engine) -> None:
    """A small default sweep (k2 x theta_d.st, 209 sets) with its heatmap, into ./quadgait-demo/."""
    from quadgait.workflows.sweep import DEMO_SWEEP

    spec = _sweep_spec((), (), None, str(DEMO_SWEEP), None, {"engine": engine})
    _run_sweep_cli(spec, Path(out_dir), overwrite=False, plot=True, quiet=quiet)


def _run_options(what: str):
    """The options ``search`` and ``atlas`` share: fixed values, the run's settings, the output."""
    options = [
        click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE", help="A fixed override. Repeatable."),
        click.option("--params", "params_file", metavar="FILE.toml",
                     help="Fixed overrides (and start point) from a file."),
        click.option("--duration", type=float, default=DEFAULTS.duration, show_default=True),
        click.option("--window", type=float, default=None, help=f"Final seconds analysed [min({DEFAULTS.record_window:g}, duration/2)]."),
        click.option("--start", type=click.Choice(START_CHOICES), default=DEFAULTS.start, show_default=True),
        click.option("--load-signal", type=click.Choice(LOAD_SIGNAL_CHOICES), default=DEFAULTS.load_signal,
                     show_default=True),
        click.option("--swing-rule", type=click.Choice(SWING_RULE_CHOICES), default=DEFAULTS.swing_rule,
                     show_default=True, help=SWING_RULE_HELP),
        click.option("--model", "model_file", metavar="FILE.xml", default=None),
        click.option("--engine", type=click.Choice(ENGINE_CHOICES), default=DEFAULTS.engine, show_default=True, help=ENGINE_HELP),
        click.option("--out", "out_dir", required=True, metavar="DIR", help="Output directory."),
        click.option("--overwrite", is_flag=True, help=f"Replace a different {what} in --out."),
        click.option("--quiet", is_flag=True, help="No progress bar."),
    ]

    def apply(command):
        for option in reversed(options):
            command = option(command)
        return command

    return apply


def _fixed_values(assignments, params_file) -> tuple[tuple[tuple[str, float], ...], tuple[tuple[str, float], ...]]:
    """The fixed model and body values of a search or an atlas (:func:`_cli_values`), sorted."""
    model_over, body_over = _cli_values(assignments, params_file)
    return tuple(sorted(model_over.items())), tuple(sorted(body_over.items()))


def _explore_settings(vary_texts, assignments, params_file, duration, window, **shared) -> dict[str, Any]:
    """The settings a search and an atlas share: the varied bounds, the fixed values (``--set`` over
    ``--params``), the run's duration and analysed window, and ``shared`` as given."""
    from quadgait.workflows import search as se

    overrides, body_overrides = _fixed_values(assignments, params_file)
    return dict(vary=tuple(se.parse_vary(t) for t in vary_texts), overrides=overrides, body_overrides=body_overrides,
                duration=duration, window=_default_window(duration) if window is None else window, **shared)


def _by_generation(run, total: int, desc: str, quiet: bool, postfix, out_dir):
    """``run(on_generation)`` under a progress bar of generations; Ctrl-C says how to resume (exit 130)."""
    from tqdm import tqdm

    bar = tqdm(total=total, unit="gen", disable=quiet, file=sys.stderr, desc=desc, dynamic_ncols=True)

    def on_generation(row: dict[str, Any]) -> None:
        bar.n = row["generation"] + 1
        bar.set_postfix(**postfix(row))
        bar.refresh()

    try:
        result = run(on_generation)
    except KeyboardInterrupt:
        bar.close()
        click.echo(f"quadgait: interrupted; finished generations are saved in {out_dir}: rerun to resume", err=True)
        sys.exit(130)
    bar.close()  # (not on an error: its message stays the only line)
    return result


@cli.command()
@click.option("--vary", "vary_texts", multiple=True, metavar="NAME=LO:HI",
              help="A searched parameter (model or body) with its bounds. Repeatable.")
@click.option("--objective", default="speed", show_default=True,
              help="What to minimise: speed, gait, pattern, cot, max_speed, regular, or a sum such as "
                   "speed+regular or speed:1.5+pattern:canter; or headline (the whole headline along --schedule).")
@click.option("--target", default=None,
              help="Speed in m/s (speed, cot), a gait name (gait) or a gait or family name (pattern: canter, ...).")
@click.option("--gait-source", type=click.Choice(GAIT_SOURCE_CHOICES), default="footfall", show_default=True,
              help="Which gait the objective reads: footfall or cpg (the neural gait).")
@click.option("--generations", type=int, default=10, show_default=True)
@click.option("--population", type=int, default=12, show_default=True)
@click.option("--seeds", type=int, default=1, show_default=True, help="CPG starts per candidate.")
@click.option("--method", type=click.Choice(METHOD_CHOICES), default="cma", show_default=True,
              help="Optimiser: cma (CMA-ES) or openai-es (antithetic ES, optax Adam; odd --population).")
@click.option("--learning-rate", type=float, default=0.05, show_default=True, help="openai-es: Adam's step size.")
@click.option("--holdout", type=int, default=4, show_default=True,
              help="Held-out CPG starts the best candidate is re-scored on before best.toml is written (0: none).")
@click.option("--aggregate", type=click.Choice(AGGREGATE_CHOICES), default="worst", show_default=True,
              help="Score of a candidate over its starts.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--sigma", type=float, default=0.25, show_default=True, help="Initial step, fraction of each range.")
@click.option("--schedule", "schedule_file", metavar="FILE.toml", default=None,
              help="The headline objective's speed schedule (and its [body]) [the bundled speed_schedule.toml].")
@_run_options("search")
def search(vary_texts, objective, target, gait_source, generations, population, seeds, method, learning_rate, holdout,
           aggregate, seed, sigma, schedule_file, assignments, params_file, duration, window, start, load_signal,
           swing_rule, model_file, engine, out_dir, overwrite, quiet) -> None:
    """CMA-ES (or OpenAI-ES) search over parameters; the best set is written to OUT/best.toml."""
    from quadgait.cache import enable_compilation_cache
    from quadgait.workflows import search as se

    spec = se.SearchSpec(
        aggregate=aggregate, generations=generations, population=population, method=method,
        learning_rate=learning_rate, holdout=holdout, schedule=schedule_file,
        **_explore_settings(vary_texts, assignments, params_file, duration, window, objective=objective, target=target,
                            gait_source=gait_source, seeds=seeds, seed=seed, sigma=sigma, start=start,
                            load_signal=load_signal, swing_rule=swing_rule, model=model_file, engine=engine),
    ).validate()
    enable_compilation_cache()
    report = _by_generation(
        lambda on_generation: se.run_search(spec, Path(out_dir), overwrite=overwrite, on_generation=on_generation),
        generations, "search", quiet, lambda row: {"best": f"{row['best_so_far']:.4g}"}, out_dir)
    best = ", ".join(f"{k}={v:.5g}" for k, v in report.best.items())
    click.echo(f"search: {report.generations_done} generations ({report.generations_run} run now, "
               f"{report.wall_s:.1f} s); start score {report.start_score:.4g}, best {report.best_score:.4g} on the "
               f"search's starts, {report.holdout_score:.4g} on {spec.holdout} held-out starts")
    click.echo(f"best: {best}")
    click.echo(f"params: {Path(out_dir) / 'best.toml'} (quadgait run --params / quadgait sweep --params)")


@cli.command()
@click.option("--vary", "vary_texts", multiple=True, metavar="NAME=LO:HI",
              help="A searched parameter (model or body) with its bounds. Repeatable.")
@click.option("--objective", default="regular", show_default=True,
              help="What makes a cell's elite (lower is better, as in search): regular, pattern, or a sum such as "
                   "regular+pattern:canter; or headline (placed by the fastest command of --schedule).")
@click.option("--target", default=None, help="Target of the objective where it needs one.")
@click.option("--gait-source", type=click.Choice(GAIT_SOURCE_CHOICES), default="footfall", show_default=True,
              help="Which gait the objective, the agreement and the elite table read.")
@click.option("--generations", type=int, default=10, show_default=True)
@click.option("--emitters", type=int, default=2, show_default=True, help="CMA-ES emitters (CMA-MAE).")
@click.option("--batch", type=int, default=8, show_default=True, help="Candidates per emitter and generation.")
@click.option("--seeds", type=int, default=2, show_default=True, help="CPG starts per candidate.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--sigma", type=float, default=0.2, show_default=True, help="Initial step, fraction of each range.")
@click.option("--speed", "speed_range", default="0:3:15", show_default=True, metavar="LO:HI:N",
              help="Measured-speed axis of the archive: range in m/s and number of cells.")
@click.option("--lag-cells", type=int, default=10, show_default=True,
              help="Cells of the fore lag (RF-LF) and hind lag (RH-LH) axes over one stride.")
@click.option("--schedule", "schedule_file", metavar="FILE.toml", default=None,
              help="The headline objective's speed schedule (and its [body]) [the bundled speed_schedule.toml].")
@_run_options("atlas")
def atlas(vary_texts, objective, target, gait_source, generations, emitters, batch, seeds, seed, sigma, speed_range,
          lag_cells, schedule_file, assignments, params_file, duration, window, start, load_signal, swing_rule, model_file, engine,
          out_dir, overwrite, quiet) -> None:
    """Gait atlas: a quality-diversity search (CMA-MAE, ribs) for the gaits at each speed."""
    from quadgait.cache import enable_compilation_cache
    from quadgait.parsing import span
    from quadgait.workflows import atlas as at

    low, high, cells = span(speed_range, f"--speed {speed_range!r}", "LO:HI:N, e.g. 0:3:15", counts=(3,), ordered=False,
                            min_count=1)
    spec = at.AtlasSpec(
        generations=generations, emitters=emitters, batch=batch, speed_low=low, speed_high=high, speed_cells=cells,
        lag_cells=lag_cells, schedule=schedule_file,
        **_explore_settings(vary_texts, assignments, params_file, duration, window, objective=objective, target=target,
                            gait_source=gait_source, seeds=seeds, seed=seed, sigma=sigma, start=start,
                            load_signal=load_signal, swing_rule=swing_rule, model=model_file, engine=engine),
    ).validate()
    enable_compilation_cache()
    report = _by_generation(
        lambda on_generation: at.run_atlas(spec, Path(out_dir), overwrite=overwrite, on_generation=on_generation),
        generations, "atlas", quiet, lambda row: {"cells": row["cells"], "gaits": row["gaits"]}, out_dir)
    click.echo(f"atlas: {report.generations_done} generations ({report.generations_run} run now, "
               f"{report.wall_s:.1f} s, {report.runs_evaluated} runs in all); "
               f"{report.cells_filled} of {report.cells_total} cells filled")
    click.echo("gaits (cells): " + ", ".join(f"{g} {n}" for g, n in report.gaits.items()))
    click.echo(f"elites: {Path(out_dir) / 'elites.parquet'}; picture: {Path(out_dir) / 'coverage.png'}")


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Tiny batches and rollouts (a smoke run of the benchmark itself).")
@click.option("--engine", "engines", type=click.Choice(ENGINE_CHOICES), multiple=True,
              help="Closed-loop engine(s) to time [both]. Repeatable.")
def bench(as_json, quick, engines) -> None:
    """Throughput of both engines' closed loops against MJX physics, a Python loop and mujoco.rollout (ratios, compile times, memory)."""
    from quadgait.bench import format_report, run_benchmark

    result = run_benchmark(quick=quick, engines=tuple(engines) or ENGINE_CHOICES)
    click.echo(json.dumps(result) if as_json else format_report(result))


@cli.group()
def plot() -> None:
    """Pictures of a finished sweep."""


@plot.command("heatmap")
@click.argument("out_dir", metavar="OUT")
@click.option("--x", "x", required=True, help="Column on the x axis (name or symbol).")
@click.option("--y", "y", required=True, help="Column on the y axis.")
@click.option("--facet", default=None, help="One panel per value of this column.")
@click.option("--select", "selects", multiple=True, metavar="NAME=VALUE", help="Keep the nearest value of a column.")
@click.option("--output", "output", default=None, metavar="FILE.png", help="Picture file [OUT/_plots/heatmap_X_Y.png].")
@click.option("--gait-source", type=click.Choice(GAIT_SOURCE_CHOICES), default="footfall", show_default=True,
              help=GAIT_SOURCE_HELP)
def plot_heatmap(out_dir, x, y, facet, selects, output, gait_source) -> None:
    """Gait-phase heatmap of a sweep: colour = gait, contours = speed."""
    from quadgait.viz import heatmap
    from quadgait.workflows import sweep as sw

    table = sw.read_sweep(out_dir)
    select = {}
    for text in selects:
        name, _, value = text.partition("=")
        from quadgait.model.params import parse_value

        select[name.strip()] = parse_value(name.strip(), value.strip())
    suffix = "" if gait_source == "footfall" else f"_{gait_source}"
    path = Path(output) if output else Path(out_dir) / sw.PLOTS / f"heatmap_{x}_{y}{suffix}.png"
    heatmap.heatmap(table, x, y, facet=facet, select=select or None, path=path, gait_source=gait_source)
    click.echo(f"plot: {path}")


@plot.command("profile")
@click.argument("out_dir", metavar="OUT")
@click.option("--x", "x", required=True, help="Column along the axis.")
@click.option("--output", "output", default=None, metavar="FILE.png")
@click.option("--gait-source", type=click.Choice(GAIT_SOURCE_CHOICES), default="footfall", show_default=True,
              help=GAIT_SOURCE_HELP)
def plot_profile(out_dir, x, output, gait_source) -> None:
    """Gait and speed along one axis of a sweep."""
    from quadgait.viz import heatmap
    from quadgait.workflows import sweep as sw

    table = sw.read_sweep(out_dir)
    suffix = "" if gait_source == "footfall" else f"_{gait_source}"
    path = Path(output) if output else Path(out_dir) / sw.PLOTS / f"profile_{x}{suffix}.png"
    heatmap.profile(table, x, path=path, gait_source=gait_source)
    click.echo(f"plot: {path}")


@cli.command()
@click.argument("video", metavar="VIDEO.mp4|VIDEO.gif")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE", help="Override a parameter. Repeatable.")
@click.option("--params", "params_file", metavar="FILE.toml", help="Parameter file.")
@click.option("--duration", type=float, default=3.0, show_default=True, help="Simulated seconds.")
@click.option("--window", type=float, default=None, help="Shown seconds, the last of the run [all of it].")
@click.option("--playback", type=float, default=1.0, show_default=True,
              help="Playback speed: 0.25 shows the run four times slower.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--start", type=click.Choice(START_CHOICES), default=DEFAULTS.start, show_default=True)
@click.option("--model", "model_file", metavar="FILE.xml", default=None)
@click.option("--fps", type=float, default=30.0, show_default=True)
@click.option("--width", type=int, default=480, show_default=True)
@click.option("--height", type=int, default=320, show_default=True)
@click.option("--camera", type=click.Choice(CAMERA_CHOICES), default="track", show_default=True,
              help="A camera that follows the trunk.")
@click.option("--engine", type=click.Choice(ENGINE_CHOICES), default=DEFAULTS.engine, show_default=True, help=ENGINE_HELP)
def render(video, assignments, params_file, duration, window, playback, seed, start, model_file, fps, width, height,
           camera, engine) -> None:
    """A video of one parameter set (MuJoCo's offscreen renderer; MUJOCO_GL=egl by default)."""
    from quadgait import body as body_mod
    from quadgait.cache import enable_compilation_cache
    from quadgait.engines.simulate import SimConfig, simulate
    from quadgait.model.params import TABLE1, from_mapping
    from quadgait.viz import render as render_mod

    path = Path(video)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise QuadgaitError(f"video file {video!r} must end in .mp4 or .gif")
    _check_writable(path, suffixes=(".mp4", ".gif"))
    if not (0 < fps <= 120):
        raise QuadgaitError(f"--fps must be in (0, 120], got {fps}")
    if not (0 < playback <= 4):
        raise QuadgaitError(f"--playback must be in (0, 4], got {playback}")
    window = duration if window is None else window
    ok, why = render_mod.rendering_available()
    if not ok:
        raise render_mod.RenderUnavailable(why)
    overrides, body_values = _cli_values(assignments, params_file)
    params = from_mapping(overrides, TABLE1)
    base = body_mod.load(model_file) if model_file else body_mod.default_body()
    config = SimConfig(duration=duration, record_window=window, record_interval=playback / fps, start=start,
                       record_qpos=True, engine=engine).validate(base)
    target = body_mod.variants([body_values], base) if body_values else base
    enable_compilation_cache()
    rollout = simulate(params, seeds=seed, body=target, config=config)
    written = render_mod.render_rollout(rollout, base, path, fps=fps, speed=playback, width=width, height=height,
                                        camera=camera)
    state = "fell" if rollout.fell[0] else ("diverged" if rollout.diverged[0] else "ok")
    click.echo(f"video: {written} (the last {window:g} s of {duration:g} s at {playback:g}x, {state}, "
               f"speed {rollout.speed()[0]:.2f} m/s)")


def _schedule_params(speed: float, schedule_file: str | None,
                     overrides: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """The seven speed parameters at ``speed`` with the schedule's [params] (its k2), and its body ([body])."""
    from quadgait.inputs.schedule import default_schedule, load_schedule

    schedule = load_schedule(schedule_file) if schedule_file else default_schedule()
    clash = sorted(set(overrides) & set(schedule.values))
    if clash:
        raise QuadgaitError(f"{clash[0]} is set by --speed (the speed schedule); do not also --set it")
    return {**dict(schedule.params), **{k: float(v) for k, v in schedule.params_at(speed).items()}}, dict(schedule.body)


def _analysis_row(row: dict[str, Any]) -> dict[str, Any]:
    out = dict(row)
    out["speed"] = row.get("speed_mps")
    return out


def _check_writable(path: Path, suffixes: tuple[str, ...] = (".png", ".svg", ".pdf")) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise QuadgaitError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    if path.suffix.lower() not in suffixes:
        raise QuadgaitError(f"file {str(path)!r} must end in {', '.join(suffixes)}")


def _fmt(value: Any, spec: str = ".2f") -> str:
    return "n/a" if value is None else format(value, spec)


def _phases(values: Any) -> str:
    """': 0.00 0.50 0.50 0.00', or '' when there are none."""
    if values is None or values[0] is None:
        return ""
    return ": " + " ".join(_fmt(_circular(v)) for v in values)


def _circular(phase: float | None) -> float | None:
    """A phase in [0, 1) as printed with 2 decimals: 0.998 shows as 0.00, not 1.00 (the same footfall)."""
    return None if phase is None else round(phase, 2) % 1.0


def _human(row: dict[str, Any], overrides: dict[str, float], config) -> str:
    setting = "Table 1" + (
        " with " + ", ".join(f"{k}={v:g}" for k, v in overrides.items()) if overrides else ""
    )
    fell = "no"
    if row["diverged"]:
        fell = f"diverged at {row['diverged_time']:.3f} s"
    elif row["fell"]:
        fell = f"yes, at {row['fell_time']:.3f} s"
    lines = [
        f"quadgait {__version__}: {setting}; seed {row['seed']}, start {config.start}, engine {config.engine}; "
        f"{config.duration:g} s simulated, last {config.record_window:g} s analysed",
        f"gait      {row['gait']} (footfalls, {row['gait_quality'] or 'n/a'}); CPG {row['cpg_gait']} "
        f"(its stance phases{_phases(row.get('cpg_phase'))})",
        f"contacts  scuffs {_fmt(row.get('scuff_rate'))} per swing, stutters {_fmt(row.get('stutter_rate'))} "
        f"per stance, flight {_fmt(row.get('flight'))} of the stride",
        f"speed     {_fmt(row['speed_mps'])} m/s   Froude {_fmt(row.get('froude'))}   "
        f"stride {_fmt(row.get('stride_period'), '.3f')} s ({row.get('n_strides', 0)} strides)",
        "          " + "  ".join(f"{leg:>5}" for leg in LEG_NAMES),
        "duty      " + "  ".join(f"{_fmt(v):>5}" for v in row.get("duty", [None] * 4)),
        "phase     " + "  ".join(f"{_fmt(_circular(v)):>5}" for v in row.get("phase", [None] * 4)),
        f"fell      {fell}",
        f"wall      {row['wall_s']:.1f} s ({row['env_steps_per_s']:.0f} env-steps/s, compile included on a first run)",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the CLI, turning bad input into one line and exit code 2."""
    try:
        cli.main(args=argv, prog_name="quadgait", standalone_mode=False)
        sys.exit(0)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except click.exceptions.Abort:
        click.echo("quadgait: interrupted", err=True)
        sys.exit(130)
    except click.ClickException as e:
        _fail(e.format_message().replace("\n", " "))
    except QuadgaitError as e:
        _fail(str(e).replace("\n", " "))
    except KeyboardInterrupt:
        click.echo("quadgait: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
