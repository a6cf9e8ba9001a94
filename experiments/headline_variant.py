"""Write the one-body campaign's best confirmed candidate as a named variant: a schedule file with its
[body] and its one k2 in [params] (issue 21), and print its figures.

Usage: python experiments/headline_variant.py --campaign runs/headline --out runs/headline/variant.toml
(``--stage refine``: from the refinement's confirmation, ``<campaign>/refine/confirm.parquet``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd
import tomli_w

sys.path.insert(0, str(Path(__file__).resolve().parent))
import headline_campaign as hc  # noqa: E402  (the campaign's decoding of a unit vector)

from quadgait.workflows import headline as hl  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", required=True, help="The campaign's --out directory (confirm.parquet).")
    ap.add_argument("--out", required=True)
    ap.add_argument("--rank", type=int, default=0, help="Which confirmed candidate, by score (0: the best).")
    ap.add_argument("--stage", choices=("confirm", "refine"), default="confirm",
                    help="The screen's confirmation, or the refinement's (more starts).")
    args = ap.parse_args()
    folder = Path(args.campaign) / ("refine" if args.stage == "refine" else "")
    confirmed = pd.read_parquet(folder / "confirm.parquet")
    confirmed = confirmed.sort_values(["met", "score"], ascending=[False, True]).reset_index(drop=True)
    row = confirmed.iloc[args.rank]
    body, model, schedule = hc.decode(row[hc.NAMES].to_numpy(float))
    doc = schedule.to_toml()
    doc["body"] = {k: float(v) for k, v in sorted(body.items())}
    doc["params"] = {k: float(v) for k, v in model.items()}
    met = [c for c in hl.CONSTRAINTS if row[f"{c}_met"]]
    origin = (f"island {row['island']}, screen round {int(row['screen_round'])}" if args.stage == "confirm"
              else f"refinement round {int(row['refine_round'])}")
    starts = 4 if args.stage == "confirm" else 8
    header = [
        "# quadgait speed schedule of the headline body (docs/headline.md): the one-body campaign's best",
        f"# confirmed candidate (experiments/headline_campaign.py, {origin}), written by experiments/headline_variant.py.",
        f"# [body]: the body; [params]: its one k2 for every speed. On confirmation (12 s runs, last 8 s, {starts} starts,",
        f"# MuJoCo C) it met {len(met)} of {len(hl.CONSTRAINTS)} headline constraints (score {row['score']:.3f}).",
        "# Check it: quadgait headline --schedule FILE --starts 4",
    ]
    text = "\n".join(header) + "\n" + tomli_w.dumps(doc)
    Path(args.out).write_text(text)
    print(text)
    print({c: round(float(row[c]), 3) for c in hl.CONSTRAINTS})
    print("K arm:", list(row["gaits_K"]), "\ncontrol:", list(row["gaits_control"]))


if __name__ == "__main__":
    main()
