"""Build docs/tutorial.ipynb (no outputs) from the cells below: ``python3 docs/_make_tutorial.py``.

Edit the cells here, not the notebook's JSON, and rebuild; tests/test_tutorial.py executes the
notebook on a tiny batch (QUADGAIT_TUTORIAL_DURATION, _GRID and _POPULATION small).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

OUT = Path(__file__).with_name("tutorial.ipynb")

CELLS = [
    ("md", """\
# quadgait tutorial: one gait, a sweep, a table, a search

This notebook walks through the Python API of `quadgait`, a batch simulator of the quadruped
model of Fukuoka, Habu & Fukui (2015, *Sci. Rep.* 5:8169). Each leg has one half-center CPG:
an extensor and a flexor neuron (Matsuoka-type, with fatigue), coupled to the other legs'
CPGs by inhibitory weights. The leg is in **swing** while its flexor neuron dominates
(`y_f > y_e`) and in **stance** otherwise; PD controllers drive a hip joint and a
telescopic knee toward the phase's targets. Two sensory feedbacks shape the rhythm: the
hip angle (gain `k1`) and the **leg loading** (gain `k2`): a loaded leg's flexor is
inhibited, so a leg that carries weight stays in stance. The paper's claim is that this
one local rule lets walks, trots and gallops emerge from the body's mechanics.

The four parts below:

1. simulate one parameter set (the paper's Table 1), draw its gait diagram and read its gait;
2. run a small parameter sweep (`k2` against the stance hip target) and draw a gait map;
3. read the sweep's table with pandas;
4. run one generation of a CMA-ES parameter search.

Every cell uses the MuJoCo C engine (`engine="mujoco"`: float64 physics in threads, the
controller compiled between steps, nothing for JAX to compile), the fast one on a CPU. The sizes come from the environment,
so that CI can run this notebook tiny:

| variable | default | meaning |
|---|---|---|
| `QUADGAIT_TUTORIAL_DURATION` | 8 | seconds simulated per parameter set (the last half is analysed) |
| `QUADGAIT_TUTORIAL_GRID` | 3 | values per sweep axis (GRID x GRID sets) |
| `QUADGAIT_TUTORIAL_POPULATION` | 8 | candidates in the search's generation |

Legs are numbered and ordered LF, LH, RF, RH (left fore, left hind, right fore, right hind)
in every array, table and plot. The plotting functions return matplotlib `Figure` objects
(no pyplot state); `%matplotlib inline` below makes the notebook draw them as pictures."""),
    ("code", """\
%matplotlib inline
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

import quadgait as qg
from quadgait.viz import heatmap, plot
from quadgait.workflows import search, sweep
from quadgait.analysis import summary

DURATION = float(os.environ.get("QUADGAIT_TUTORIAL_DURATION", "8"))  # s simulated per set
WINDOW = DURATION / 2  # the last half is recorded and analysed (the first half lets the CPGs settle)
GRID = int(os.environ.get("QUADGAIT_TUTORIAL_GRID", "3"))  # values per sweep axis
POPULATION = int(os.environ.get("QUADGAIT_TUTORIAL_POPULATION", "8"))  # candidates per search generation
ENGINE = "mujoco"  # MuJoCo C: no JAX compile; "mjx" runs the fused JAX engine instead

work = Path(tempfile.mkdtemp(prefix="quadgait-tutorial-"))  # the sweep and the search write here
print(f"quadgait {qg.__version__}: {DURATION:g} s per set, last {WINDOW:g} s analysed; output in {work}")"""),
    ("md", """\
## 1. One parameter set: Table 1

`qg.TABLE1` holds the paper's Table 1 (readable names, e.g. `load_feedback_gain`, and the
paper's symbols, e.g. `k2`, both work everywhere). `qg.simulate` runs a batch of parameter
sets; here a batch of one. Each set starts from a random CPG state drawn from its `seed`, so
the gait has to emerge rather than being imposed. The rollout records, over the last
`WINDOW` seconds, each foot's ground contact, each CPG's swing/stance phase, the foot loads
and the trunk's position and orientation."""),
    ("code", """\
p = qg.TABLE1
print(f"k2 = {float(p.load_feedback_gain)} 1/N, theta_d.st = {float(p.hip_target_stance)} rad, "
      f"s = {float(p.descending_drive)}, T_r = {float(p.rise_time)} s")

body = qg.default_body()  # the bundled cat-sized body (quadgait/assets/quadruped.xml)
config = qg.SimConfig(duration=DURATION, record_window=WINDOW, engine=ENGINE)
rollout = qg.simulate(qg.TABLE1, seeds=0, config=config)
rec = rollout.recording
print(f"{rollout.size} set, {rec.contact.shape[1]} samples {rollout.record_dt * 1e3:g} ms apart, "
      f"wall time {rollout.wall_time:.2f} s")"""),
    ("md", """\
The gait analysis (`summary.analyze_rollout`) names the gait twice:

- `gait` from the **footfalls**: the touchdown phase of each foot relative to LF over the
  regular strides, named by Hildebrand-style rules (walk, trot, pace, canter, gallop, ...);
- `cpg_gait` from the **CPGs' own stance phases**, the neural gait.

They differ where the body does not follow the rhythm (a foot that lands late, or stutters).
`irregular` means there is no steady rhythm in the window (expected in a very short run,
while the CPGs are still settling); `fell` that the trunk dropped or tipped over.
The duty factor is the fraction of the stride a foot is on the ground."""),
    ("code", """\
analysis = summary.analyze_rollout(rollout, body)
row = analysis.row(0)  # a plain dict for set 0

print(f"gait      {row['gait']} (footfalls, {row['gait_quality']}); CPG gait {row['cpg_gait']}")
print(f"speed     {rollout.speed()[0]:.2f} m/s, Froude {analysis.froude[0]:.2f}, "
      f"stride {analysis.stride_period[0]:.3f} s ({analysis.n_strides[0]} regular strides)")
print("duty      " + "  ".join(f"{leg} {d:.2f}" for leg, d in zip(qg.LEGS, analysis.duty[0])))
print("phase     " + "  ".join(f"{leg} {ph:.2f}" for leg, ph in zip(qg.LEGS, analysis.phase[0])))
print(f"fell      {bool(rollout.fell[0])}")"""),
    ("md", """\
The gait diagram: one row per leg, time along x. Coloured bars are the foot on the ground
(the colour names the footfall gait); the thin grey bar under each leg's footfalls marks its
CPG's stance phases (extensor dominant). Red marks flag contacts inside a CPG swing (scuffs) and lifts
inside a CPG stance (stutters). In a trot the diagonal pairs (LF + RH, LH + RF) move together."""),
    ("code", """\
plot.gait_diagram(rec.contact[0], rollout.record_dt, row, t0=rollout.record_start, swing=rec.swing[0])"""),
    ("md", """\
## 2. A small sweep: loading feedback against the stance hip target

A sweep runs every combination of its axes' values as one batch and writes the result
as Parquet chunks (one row per set) into a directory, with a manifest of its settings, so an
interrupted sweep resumes where it stopped. Here `k2` (the loading feedback gain: how much a
leg's load inhibits its flexor) is crossed with `theta_d_st` (the hip angle the stance PD
controller pulls toward: how far back the leg pushes, one of the paper's speed parameters).
An axis is written `name=lo:hi:n` (n values, ends included) or `name=v1,v2,...`, as on the
command line (`quadgait sweep --axis k2=0:0.2:3 ...`)."""),
    ("code", """\
spec = sweep.SweepSpec(
    axes=(sweep.parse_axis(f"k2=0:0.2:{GRID}"), sweep.parse_axis(f"theta_d_st=-1.0:-0.4:{GRID}")),
    duration=DURATION, window=WINDOW, engine=ENGINE,
)
sweep_dir = work / "sweep"
report = sweep.run_sweep(spec, sweep_dir)
print(f"{report.n_sets} sets in {report.n_chunks} chunk(s), {report.wall_s:.1f} s "
      f"({report.env_steps_per_s:,.0f} env-steps/s)")"""),
    ("md", """\
The heatmap colours each cell of the (k2, theta_d.st) grid by its gait and writes the mean
speed (m/s) in it. A cross marks a cell whose CPG gait differs from its footfall gait, a red
triangle one whose feet stutter or scuff. `gait_source="cpg"` colours by the neural gait."""),
    ("code", """\
table = pd.read_parquet(sweep_dir)  # every chunk of the directory, one row per set
heatmap.heatmap(table, "k2", "theta_d_st")"""),
    ("md", """\
## 3. The sweep's table with pandas

Each row holds every model parameter under its readable name (`load_feedback_gain` is `k2`,
`hip_target_stance` is `theta_d.st`), the CPG start `seed`, both gaits, `speed_mps`, Froude
number, duty factors and phases per leg (`duty_LF`, `phase_RF`, ...), the phase spread
(0 = every stride alike) and the `fell` / `diverged` flags. It is an ordinary DataFrame."""),
    ("code", """\
print(f"{len(table)} rows, {table.shape[1]} columns")
columns = ["load_feedback_gain", "hip_target_stance", "seed", "gait", "cpg_gait", "speed_mps", "fell"]
table.sort_values("set_id")[columns]"""),
    ("md", """\
How often each gait occurs, how the footfall and CPG gaits agree, and a `groupby`: at each
loading feedback gain, the fraction of trotting sets, the falls, and the mean speed of the sets
that stayed up."""),
    ("code", """\
print(table["gait"].value_counts().to_string(), end="\\n\\n")
print(pd.crosstab(table["gait"], table["cpg_gait"]), end="\\n\\n")
(table.assign(trot=table["gait"].eq("trot"), speed_up=table["speed_mps"].where(~table["fell"]))
      .groupby("load_feedback_gain")
      .agg(sets=("gait", "size"), trot_fraction=("trot", "mean"), fell=("fell", "sum"),
           mean_speed_up=("speed_up", "mean")))"""),
    ("md", """\
## 4. One generation of a parameter search

`run_search` looks for parameters that minimise an objective (lower is better) with
CMA-ES, inside the bounds of its `vary` parameters, starting from Table 1. Here it seeks a
speed of 1.2 m/s by varying the stance hip target and the descending drive `s` (the tonic
input to every CPG neuron). The `speed` objective scores |speed - target|, plus 10 for a
fall. Each generation's candidates run as one batch; the best candidate is then re-scored
on held-out CPG starts (`holdout`, 4 by default), since the best of many candidates is
flattered by the starts it was scored on. The history and the best parameter file
(`best.toml`, loadable by `quadgait run --params`) are written into the output directory.
A real search runs tens of generations (`generations=20`); here one."""),
    ("code", """\
search_spec = search.SearchSpec(
    vary=(search.parse_vary("theta_d_st=-1.0:-0.4"), search.parse_vary("s=1.4:2.4")),
    objective="speed", target=1.2, generations=1, population=POPULATION,
    duration=DURATION, window=WINDOW, engine=ENGINE,
)
found = search.run_search(search_spec, work / "search")
print(search.read_history(work / "search").to_string(index=False), end="\\n\\n")
print((work / "search" / "best.toml").read_text())"""),
    ("code", """\
best = ", ".join(f"{name} = {value:.3f}" for name, value in found.best.items())
print(f"best score {found.best_score:.4f} (Table 1 scored {found.start_score:.4f}, "
      f"held-out starts {found.holdout_score:.4f}) at {best}")"""),
    ("md", """\
## Where next

- The same from the command line: `quadgait run`, `quadgait sweep`, `quadgait plot heatmap`,
  `quadgait search` ([cli.md](cli.md)).
- How the gaits are named: [gait_analysis.md](gait_analysis.md); the model's equations and the
  readings chosen where the paper is silent: [model.md](model.md).
- The two engines and how they agree: [engines.md](engines.md); what the model reproduces of
  the paper: [reproduction.md](reproduction.md)."""),
]


def build() -> nbformat.NotebookNode:
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.cells = [new_markdown_cell(src) if kind == "md" else new_code_cell(src) for kind, src in CELLS]
    # Stable cell ids, so that a rebuild of unchanged cells gives the same JSON.
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i:02d}"
    return nb


def main() -> None:
    nb = build()
    nbformat.validate(nb)
    nbformat.write(nb, OUT)
    print(f"wrote {OUT} ({len(nb.cells)} cells)")


if __name__ == "__main__":
    main()
