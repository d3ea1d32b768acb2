"""Draw the README's figure from a real run: the paper's open-loop study (Fig. 4, the path of
MM against CM), ``python docs/readme_figure.py [--out docs/readme-figure.png]``."""

from __future__ import annotations

import argparse
from pathlib import Path

from twbr_cli import run_scenario
from twbr_cli.report.raster import png_bytes

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "readme-figure.png")
    args = parser.parse_args()
    study = run_scenario(ROOT / "scenarios" / "paper-open-loop.yaml")
    fig = study.figures("fig4")["fig4"]
    fig.set_size_inches(7.0, 4.6)
    if args.out.suffix.lower() == ".png":
        args.out.write_bytes(png_bytes(fig, dpi=90))  # drawn once, its lines reduced to its pixels
    else:
        fig.savefig(args.out, dpi=90)
    drift = ", ".join(f"{c.id} {c.result.energy['max_rel_drift']:.1e}" for c in study)
    t_end = study.scenario.settings.t_end
    print(f"{args.out}: the path of each case over {t_end:g} s (energy drift {drift})")


if __name__ == "__main__":
    main()
