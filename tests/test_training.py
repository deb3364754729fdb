"""Training end to end on a tiny model: train, export ONNX, reload, same outputs as torch."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from mocapnet_total.cli import build_parser  # noqa: E402
from mocapnet_total.cli.train import config_from  # noqa: E402
from mocapnet_total.errors import MocapnetError  # noqa: E402
from mocapnet_total.face.ensemble import load_region, model_dir  # noqa: E402
from mocapnet_total.face.tasks import TASKS, TrainConfig  # noqa: E402
from mocapnet_total.face.training import Trained, make_data, r2_scores, train  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Trained, object]:
    out = tmp_path_factory.mktemp("models")
    torch.set_num_threads(1)
    config = TrainConfig(samples=4096, held_out=1024, epochs=3, width=48, depth=6, batch=128)
    trained = train("mouth", config, out_dir=out, progress=False)
    json.dumps(trained.card)  # the card is plain data, as written beside the graph
    return trained, out


def test_exported_graph_matches_the_torch_model(tiny: tuple[Trained, object]) -> None:
    trained, out = tiny
    model = trained.model
    task = TASKS["mouth"]
    x, _ = make_data(task, 256, seed=123)
    with torch.no_grad():
        expected = task.denormalise(model(torch.from_numpy(x)).numpy())
    onnx = load_region("mouth", out, precision="fp32")
    got = onnx.predict(x)
    assert got.shape == (len(x), len(task.channels))
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-3)
    # Batch of one and empty batch: the dynamic batch dimension.
    np.testing.assert_allclose(onnx.predict(x[:1]), expected[:1], rtol=1e-4, atol=1e-3)
    assert onnx.predict(x[:0]).shape == (0, len(task.channels))


def test_training_writes_the_int8_graph_and_scores_it(tiny: tuple[Trained, object]) -> None:
    card, out = tiny[0].card, tiny[1]
    assert (out / "mouth.int8.onnx").is_file()
    entry = json.loads((out / "mouth.json").read_text())["int8"]
    assert entry == card["int8"]
    assert entry["bytes"] < entry["float32_bytes"] / 2
    assert set(entry["r2"]) == set(card["r2"])
    # the same held-out rows: int8 keeps what float32 learnt
    assert abs(entry["r2"]["jaw_Xrotation"] - card["r2"]["jaw_Xrotation"]) < 0.02
    x, _ = make_data(TASKS["mouth"], 128, seed=7)
    int8, fp32 = load_region("mouth", out), load_region("mouth", out, precision="fp32")
    assert int8.precision == "int8"
    assert 0 < np.abs(int8.predict(x) - fp32.predict(x)).mean() < 0.5


def test_model_card_has_what_users_and_the_runtime_need(tiny: tuple[Trained, object]) -> None:
    _, out = tiny
    card = json.loads((out / "mouth.json").read_text())
    for key in ("region", "channels", "units", "ranges", "r2", "samples", "seed",
                "train_seconds", "command", "descriptor"):
        assert key in card
    assert card["channels"] == list(TASKS["mouth"].channels)
    assert set(card["r2"]) == set(card["channels"])
    assert card["samples"] > 3000  # rows kept after the 15 % occlusion rule


def test_even_a_tiny_model_learns_the_jaw(tiny: tuple[Trained, object]) -> None:
    """Three epochs on 4k samples already explain part of jaw opening on unseen faces."""
    card = tiny[0].card
    assert card["r2"]["jaw_Xrotation"] > 0.2


def test_the_cards_command_repeats_the_recipe(tmp_path: Path) -> None:
    """The card names the options that made it: parsed by the CLI, they give the same
    recipe back (a longer schedule, the mean face alone)."""
    torch.set_num_threads(1)
    config = TrainConfig(samples=2048, held_out=512, epochs=2, width=32, depth=6, batch=128,
                         patience=5, min_gain=0.002, lr_schedule="cosine", identity_range=0.0)
    card = train("mouth", config, progress=False).card
    assert card["command"].startswith("mocapnet-total train --region mouth")
    args = build_parser().parse_args([*card["command"].split()[1:], "--out", str(tmp_path)])
    got = config_from(args)
    for field in ("samples", "epochs", "width", "depth", "patience", "min_gain",
                  "lr_schedule", "identity_range"):
        assert getattr(got, field) == getattr(config, field), field
    assert card["training"]["lr_schedule"] == "cosine"
    assert card["training"]["identity_range"] == 0.0
    args.identity_range = -1.0
    with pytest.raises(MocapnetError, match=r"identity_range must be ≥ 0, got -1\.0"):
        config_from(args)


def test_r2_of_a_perfect_and_a_constant_prediction() -> None:
    truth = np.random.default_rng(0).normal(size=(100, 3))
    np.testing.assert_allclose(r2_scores(truth, truth), 1.0)
    np.testing.assert_allclose(r2_scores(np.zeros_like(truth) + truth.mean(0), truth), 0.0,
                               atol=1e-12)


@pytest.mark.parametrize("region", ["reye", "mouth", "head"])
def test_the_default_recipe_is_the_shipped_networks(region: str) -> None:
    """``mocapnet-total train --region R`` with no options trains what ships: each card's
    architecture and recipe are TrainConfig's defaults, so its command names no option
    beyond those the defaults already give (the cards were written before they changed)."""
    card = json.loads((model_dir() / f"{region}.json").read_text())
    d = TrainConfig()
    assert (card["architecture"]["width"], card["architecture"]["depth"]) == (d.width, d.depth)
    assert card["architecture"]["dropout"] == d.dropout
    for key in ("lr", "batch", "epochs", "patience", "min_gain", "lr_schedule",
                "identity_range"):
        assert card["training"][key] == getattr(d, key), key
    args = build_parser().parse_args(card["command"].split()[1:])
    assert config_from(args) == replace(d, samples=args.samples)
    assert args.samples == d.samples

