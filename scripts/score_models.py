"""Re-score model cards from the exported graphs (onnxruntime), on the held-out protocol.

Fills ``r2``, ``r2_noise_free``, ``mae_degrees*`` and the R² gap statement of each
``<region>.json`` exactly as
``mocapnet-total train`` does at the end of training (same seed, same samples), for
cards written before a score was added. Needs the ``train`` extra (for make_data only).

    python scripts/score_models.py [--dir mocapnet_total/face/models] [--n 16384]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mocapnet_total.face.ensemble import load_region, model_dir
from mocapnet_total.face.tasks import TASKS
from mocapnet_total.face.training import HELD_OUT_SEED_OFFSET, held_out_scores, r2_gap_entries


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=model_dir())
    ap.add_argument("--n", type=int, default=None, help="held-out samples (default: card's)")
    args = ap.parse_args()
    for name, task in TASKS.items():
        model = load_region(name, args.dir, threads=2)
        card = model.card
        n = args.n or card.get("held_out", {}).get("requested", 2**14)
        scores = held_out_scores(task, model.predict, card["seed"] + HELD_OUT_SEED_OFFSET, n,
                                 model.variant)
        card.update(scores)
        card.update(r2_gap_entries(name, scores["r2"]))
        (args.dir / f"{name}.json").write_text(json.dumps(card, indent=1) + "\n")
        print(name, "R²", scores["r2"], "noise-free", scores["r2_noise_free"])


if __name__ == "__main__":
    main()
