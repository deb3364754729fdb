"""Training of the face ensembles (``mocapnet-total train``; needs the ``train`` extra).

The paper's encoder: dense layers with a skip connection every three layers, 20 %
dropout up to layer 8, swish, MSE on outputs normalised to [−2, 2], Adam at 0.00017,
at most 24 epochs with early stopping. Deviations, measured and recorded in the model
card: one encoder per region emits all of its channels at once (the paper trains one
encoder per channel, each initialised from its parent) — on this project's CPU budget a
grouped encoder trains every channel from every sample at 1/C of the cost; and the
defaults (:class:`~mocapnet_total.face.tasks.TrainConfig`, what ships) are half the
paper's width, Adam at 0.001 on batches of 256, up to 60 epochs on a cosine schedule.

Data: the sample engine, Sobol over the region's channels; the right-eye task also reads
every sample's left eye through the mirror (the paper's symmetry), doubling its data.
Held-out data comes from another seed, so its identities were never drawn for training,
and carries a fixed detector noise of 1.5 % of d_outer.
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from mocapnet_total.face.descriptor import ensrm, ensrm_left_eye
from mocapnet_total.face.ensemble import load_region
from mocapnet_total.face.head_pose import face_centre, neck1_from_head_rotation, viewing_rotation
from mocapnet_total.face.quantize import write_int8
from mocapnet_total.face.sampling import SampleConfig, generate
from mocapnet_total.face.tasks import (
    DESCRIPTOR_VARIANT,
    HEAD_TARGET,
    R2_GAP,
    R2_GOALS,
    TASKS,
    Task,
    TrainConfig,
    centre_points,
    left_eye_channels,
    r2_shortfall,
)
from mocapnet_total.landmarks import OCCLUSION_THRESHOLD
from mocapnet_total.progress import progress as progress_bar

log = logging.getLogger(__name__)

HELD_OUT_SEED_OFFSET = 1_000_003
HELD_OUT_NOISE = 0.015


class Encoder(nn.Module):
    """Dense encoder with a skip connection around every three layers (paper Fig. 2)."""

    def __init__(self, n_in: int, n_out: int, width: int = 256, depth: int = 9,
                 dropout: float = 0.2, dropout_layers: int = 8) -> None:
        super().__init__()
        self.stem = nn.Linear(n_in, width)
        self.layers = nn.ModuleList(nn.Linear(width, width) for _ in range(depth - 1))
        self.drops = nn.ModuleList(
            nn.Dropout(dropout if i < dropout_layers else 0.0) for i in range(depth))
        self.head = nn.Linear(width, n_out)
        self.act = nn.SiLU()  # swish

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.drops[0](self.act(self.stem(x)))
        skip = h
        for i, layer in enumerate(self.layers, start=1):
            h = self.drops[i](self.act(layer(h)))
            if i % 3 == 2:  # layers 3, 6, 9 (1-based, counting the stem) close a block
                h = h + skip
                skip = h
        return self.head(h)


class Denormalise(nn.Module):
    """Wraps an encoder so the exported graph emits degrees, not [−2, 2]."""

    def __init__(self, encoder: nn.Module, task: Task) -> None:
        super().__init__()
        self.encoder = encoder
        self.register_buffer("lo", torch.tensor(task.lo))
        self.register_buffer("span", torch.tensor((task.hi - task.lo) / 4.0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.lo + (self.encoder(x) + 2.0) * self.span


def make_data(task: Task, n: int, seed: int, config: SampleConfig | None = None,
              variant: str = DESCRIPTOR_VARIANT) -> tuple[np.ndarray, np.ndarray]:
    """Descriptors (M, K·K) and target channels (M, C) of ``n`` samples (M ≈ n, 2n eyes).

    Rows whose region would not run (more than 15 % of its input missing) are dropped:
    the runtime never shows them to the network.
    """
    sobol_region = "reye" if task.name == "reye" else task.name
    s = generate(n, region=sobol_region, seed=seed, config=config)
    if task.name == "head":
        ray = viewing_rotation(face_centre(s.points, centre_points()), s.camera)
        local = np.einsum("nji,njk->nik", ray, s.head_rotation.astype(float))
        y = neck1_from_head_rotation(local).astype(np.float32)
    else:
        cols = [s.channel_names.index(c) for c in task.channels]
        y = s.values[:, cols]
    d = ensrm(s.points, task.region, variant=variant)
    xs, ys = [d.flat()[d.usable]], [y[d.usable]]
    if task.name == "reye":
        from mocapnet_total.face.tasks import mirror_signs

        left = ensrm_left_eye(s.points, variant=variant)
        cols = [s.channel_names.index(c) for c in left_eye_channels()]
        y_left = s.values[:, cols] * mirror_signs()
        xs.append(left.flat()[left.usable])
        ys.append(y_left[left.usable])
    return np.concatenate(xs), np.concatenate(ys).astype(np.float32)


def r2_scores(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Coefficient of determination per column."""
    ss_res = ((pred - truth) ** 2).sum(axis=0)
    ss_tot = ((truth - truth.mean(axis=0)) ** 2).sum(axis=0)
    return 1.0 - ss_res / np.maximum(ss_tot, 1e-12)


def r2_gap_entries(region: str, r2: dict[str, float]) -> dict:
    """The card's statement of where R² falls short of the goal, and why."""
    short = r2_shortfall(r2, region)
    return {"r2_goal": R2_GOALS[region], "r2_below_goal": short,
            "r2_gap_explained": R2_GAP if short else ""}


def held_out_scores(task: Task, predict, seed: int, n: int,
                    variant: str = DESCRIPTOR_VARIANT, reference=None) -> dict:
    """R² and MAE per channel on held-out faces, with detector noise and without.

    ``predict`` maps (M, K·K) descriptors to (M, C) degrees (torch or onnxruntime). The
    noise-free scores show what the model learnt; the gap to the noisy ones is what
    1.5 % of d_outer of 2D noise costs (for gaze: ~6° per axis on a 1.2 cm eyeball).
    ``reference``, another predict (the float32 graph beside its int8 copy), adds
    ``difference_deg``: mean and largest |predict − reference| on the noisy rows.
    """
    out: dict = {}
    for key, noise in (("", HELD_OUT_NOISE), ("_noise_free", 0.0)):
        cfg = SampleConfig(noise=(noise, noise))
        x, y = make_data(task, n, seed, cfg, variant=variant)
        pred = predict(x)
        if reference is not None and key == "":
            diff = np.abs(np.asarray(pred, np.float64) - reference(x))
            out["difference_deg"] = {"mean": round(float(diff.mean()), 4),
                                     "max": round(float(diff.max()), 3), "rows": len(x)}
        r2 = r2_scores(pred, y)
        mae = np.abs(pred - y).mean(axis=0)
        out["r2" + key] = {c: round(float(v), 4) for c, v in zip(task.channels, r2, strict=True)}
        out["mae_degrees" + key] = {c: round(float(v), 3)
                                    for c, v in zip(task.channels, mae, strict=True)}
        out["held_out_rows" + key] = len(x)
    return out


@dataclass(frozen=True)
class Trained:
    """What :func:`train` gives back: the model card (plain JSON data, as written beside
    the graph) and the trained torch module."""

    card: dict
    model: nn.Module


_FLAGS = {"width": "width", "depth": "depth", "epochs": "epochs", "patience": "patience",
          "min_gain": "min-gain", "lr_schedule": "schedule", "identity_range": "identity-range"}
"""TrainConfig fields and the ``train`` options that set them, for the card's command."""


def train(task_name: str, config: TrainConfig, out_dir: Path | None = None,
          progress: bool = True) -> Trained:
    """Train one region's encoder, export ``<region>.onnx``, its int8 copy
    ``<region>.int8.onnx`` and ``<region>.json``; the card."""
    task = TASKS[task_name]
    torch.manual_seed(config.seed)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    t0 = time.perf_counter()
    x, y = make_data(task, config.samples, config.seed,
                     SampleConfig(identity_range=config.identity_range), variant=config.variant)
    held = SampleConfig(noise=(HELD_OUT_NOISE, HELD_OUT_NOISE))
    xv, yv = make_data(task, config.held_out, config.seed + HELD_OUT_SEED_OFFSET, held,
                       variant=config.variant)
    t_data = time.perf_counter() - t0
    xt = torch.from_numpy(x).to(device)
    yt = torch.from_numpy(task.normalise(y).astype(np.float32)).to(device)
    xvt = torch.from_numpy(xv).to(device)
    yvt = torch.from_numpy(task.normalise(yv).astype(np.float32)).to(device)
    model = Encoder(task.n_inputs, len(task.channels), config.width, config.depth,
                    config.dropout, config.dropout_layers).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    schedule = (torch.optim.lr_scheduler.CosineAnnealingLR(opt, config.epochs)
                if config.lr_schedule == "cosine" else None)
    loss_fn = nn.MSELoss()
    best, best_state, stale, history = float("inf"), None, 0, []
    deadline = t0 + 60 * config.max_minutes
    n = len(xt)
    for epoch in range(config.epochs):
        model.train()
        order = torch.randperm(n, device=device)
        bar = progress_bar(range(0, n, config.batch), desc=f"{task_name} epoch {epoch + 1}",
                   unit="batch", disable=not progress, leave=False, mininterval=1.0)
        total = 0.0
        for i in bar:
            idx = order[i:i + config.batch]
            opt.zero_grad(set_to_none=True)
            loss = loss_fn(model(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        model.eval()
        with torch.no_grad():
            val = float(loss_fn(model(xvt), yvt))
        history.append({"epoch": epoch + 1, "train_loss": total / n, "held_out_loss": val})
        log.info("%s epoch %d: train %.4f held-out %.4f", task_name, epoch + 1, total / n, val)
        if progress:
            tqdm.write(f"{task_name} epoch {epoch + 1}: train {total / n:.4f}  "
                       f"held-out {val:.4f}")
        if schedule is not None:
            schedule.step()
        if val < best * (1.0 - config.min_gain):
            best, stale = val, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
        if stale >= config.patience or time.perf_counter() > deadline:
            break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()

    def predict(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return task.denormalise(model(torch.from_numpy(x).to(device)).cpu().numpy())

    scores = held_out_scores(task, predict, config.seed + HELD_OUT_SEED_OFFSET,
                             config.held_out, config.variant)
    train_seconds = time.perf_counter() - t0
    card = {
        "region": task_name,
        "descriptor": {"region": task.region.name, "size": task.region.size,
                       "variant": config.variant,
                       "threshold": OCCLUSION_THRESHOLD},
        "input": "ensrm", "output": "channels",
        **({"target": HEAD_TARGET} if task_name == "head" else {}),
        "channels": list(task.channels),
        "units": "degrees",
        "ranges": {c: [float(lo), float(hi)] for c, lo, hi in
                   zip(task.channels, task.lo, task.hi, strict=True)},
        **scores,
        **r2_gap_entries(task_name, scores["r2"]),
        "held_out": {"samples": len(xv), "requested": config.held_out,
                     "seed": config.seed + HELD_OUT_SEED_OFFSET,
                     "noise_fraction_of_d_outer": HELD_OUT_NOISE,
                     "identities": "drawn from another seed: none seen in training"},
        "samples": len(x),
        "seed": config.seed,
        "architecture": {"width": config.width, "lambda": config.width / 256,
                         "depth": config.depth, "dropout": config.dropout,
                         "dropout_layers": config.dropout_layers, "activation": "swish",
                         "skip_every": 3, "grouped_outputs": True,
                         "parameters": sum(p.numel() for p in model.parameters())},
        "training": {**{k: v for k, v in asdict(config).items()
                        if k in ("lr", "batch", "epochs", "patience", "min_gain",
                                 "lr_schedule", "identity_range")},
                     "device": str(device), "history": history,
                     "data_seconds": round(t_data, 1)},
        "train_seconds": round(train_seconds, 1),
        "command": f"mocapnet-total train --region {task_name} --samples {config.samples}"
                   + "".join(f" --{flag} {getattr(config, k)}" for k, flag in _FLAGS.items()
                             if getattr(config, k) != getattr(TrainConfig(), k)),
    }
    if out_dir is not None:
        export(model, task, Path(out_dir) / f"{task_name}.onnx")
        (Path(out_dir) / f"{task_name}.json").write_text(json.dumps(card, indent=1) + "\n")
        card["int8"] = write_int8(out_dir, task_name, score=int8_scores)  # auto on int8 CPUs
    return Trained(card, model)


def export(model: nn.Module, task: Task, path: Path) -> None:
    """One ONNX graph per region, dynamic batch, degrees out."""
    path.parent.mkdir(parents=True, exist_ok=True)
    wrapped = Denormalise(model.cpu().eval(), task).eval()
    dummy = torch.zeros(1, task.n_inputs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(wrapped, dummy, str(path), input_names=["ensrm"],
                          output_names=["channels"], opset_version=17,
                          dynamic_axes={"ensrm": {0: "batch"}, "channels": {0: "batch"}},
                          dynamo=False)


def int8_scores(base: Path, region: str, card: dict) -> dict:
    """Held-out scores of the int8 graph, on the rows the float32 card was scored on, and
    how far it is from the float32 graph there."""
    fp32 = load_region(region, base, precision="fp32")
    int8 = load_region(region, base, precision="int8", check=False)
    held = card["held_out"]
    requested = held.get("requested", TrainConfig().held_out)  # older cards: the default
    scores = held_out_scores(TASKS[region], int8.predict, held["seed"], requested,
                             card["descriptor"]["variant"], reference=fp32.predict)
    return {"r2": scores["r2"], "mae_degrees": scores["mae_degrees"],
            "r2_noise_free": scores["r2_noise_free"],
            "mae_degrees_noise_free": scores["mae_degrees_noise_free"],
            "difference_from_float32_deg": scores["difference_deg"]}
