#!/usr/bin/env python3
"""Trains APS's learned flower detector, *flowernet*, and exports it to ONNX.

The model is a small fully convolutional network in the CenterNet manner: an RGB image in, at
a quarter of its resolution four maps out — the probability that a flower's centre lies in the
cell, the centre's position inside the cell (x, y, in [0, 1]) and the flower's diameter (px).
It runs at the image's own ground sampling distance (trained at 2–5 mm/px).

    layer   kernel  stride  dilation  channels   resolution
    conv1   3×3     2       1         3 → 16     1/2        BatchNorm, ReLU
    conv2   3×3     2       1         16 → 32    1/4        BatchNorm, ReLU
    conv3   3×3     1       1         32 → 32    1/4        BatchNorm, ReLU
    conv4   3×3     1       2         32 → 32    1/4        BatchNorm, ReLU
    head    1×1     1       1         32 → 4     1/4        sigmoid, sigmoid ×2, exp

Receptive field 31 px; about 1 550 multiply-adds a pixel; 24 k parameters (≈ 100 kB).

Data: the scenes of ``cargo run --release --example detector_dataset -- DIR N`` (rendered by
``aps_sim::ortho`` with every setting drawn at random; seeds from 1000, so that the held-out
scenes of the tests and benchmarks, seeds below 100, are never seen). Loss: the CenterNet focal
loss on the centre map (Gaussian targets), L1 on the offsets and the log-diameter at centres.

Usage (a Python with torch, onnx and pillow; the shipped model, as it was made — about
30 minutes on 2 cores; the second run fine-tunes the first on scenes richer in distractors,
the third — 6 minutes, 2026-12-24 — fine-tunes that one on hard negatives: half the scenes
without a visible flower and 20–60 distractors per m², with a set of ordinary scenes beside
them so that the flowers are not forgotten; it took the false positives on the held-out
distractor scenes from 2 to 1 on 19.2 m²):

    cargo run --release --example detector_dataset -- /tmp/a 500 1000 0.15
    cargo run --release --example detector_dataset -- /tmp/b 600 3000 0.35
    cargo run --release --example detector_dataset -- /tmp/c 600 5000 0.6
    cargo run --release --example detector_dataset -- /tmp/hn 500 9000 0.6 20..60
    cargo run --release --example detector_dataset -- /tmp/hp 300 11000 0.15
    python scripts/train_detector.py /tmp/a /tmp/b --steps 7000 --out /tmp/first.onnx
    python scripts/train_detector.py /tmp/b /tmp/c --init /tmp/first.pt --lr 1e-3 --steps 2000 \
        --out /tmp/second.onnx
    python scripts/train_detector.py /tmp/hn /tmp/hp --init /tmp/second.onnx --lr 5e-4 --steps 1500 \
        --out crates/aps-vision/models/flowernet.onnx \
        --yolov8-test-model data/models/flowernet-yolov8.onnx

(``--init`` takes a ``.pt`` the script wrote or a flowernet ``.onnx``: the shipped model can be
fine-tuned on a user's own scenes the same way.)

The input normalisation the model expects — ``(pixel / 255 − 0.5) / 0.25`` per channel, RGB,
NCHW — and its decoding are the defaults of ``aps_vision::model::ModelSettings``.
"""

import argparse
import csv
import json
import math
import pathlib
import random
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image

STRIDE = 4
MEAN, STD = 0.5, 0.25


class FlowerNet(nn.Module):
    def __init__(self) -> None:
        super().__init__()

        def block(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
            return nn.Sequential(
                nn.Conv2d(cin, cout, 3, stride, dilation, dilation=dilation, bias=False),
                nn.BatchNorm2d(cout),
                nn.ReLU(inplace=True),
            )

        self.body = nn.Sequential(block(3, 16, 2), block(16, 32, 2), block(32, 32), block(32, 32, 1, 2))
        self.head = nn.Conv2d(32, 4, 1)
        nn.init.constant_(self.head.bias, 0.0)
        with torch.no_grad():
            self.head.bias[0] = -4.0  # few cells hold a centre
            self.head.bias[3] = math.log(9.0)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.logits(x)
        return torch.cat([torch.sigmoid(y[:, 0:3]), torch.exp(y[:, 3:4])], 1)


class AsYolov8(nn.Module):
    """flowernet behind a YOLOv8 detection head's output, ``[1, 4 + 1, N]`` (box centre x, y,
    width, height in input px, and one class score), for a fixed input: the layout of a
    YOLO-family export, to test that path of ``aps_vision::model`` against the centre maps.
    Like a YOLO export with its NMS left out, it outputs every cell."""

    def __init__(self, net: FlowerNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.net(x)
        n, _, h, w = y.shape
        heat = y[:, 0:1]
        gy = torch.arange(h, dtype=torch.float32).view(1, 1, h, 1).expand(n, 1, h, w)
        gx = torch.arange(w, dtype=torch.float32).view(1, 1, 1, w).expand(n, 1, h, w)
        cx = (gx + y[:, 1:2]) * STRIDE
        cy = (gy + y[:, 2:3]) * STRIDE
        d = y[:, 3:4]
        return torch.cat([cx, cy, d, d, heat], 1).reshape(n, 5, h * w)


def load_onnx(model: FlowerNet, path: pathlib.Path) -> None:
    """Sets ``model``'s weights from a flowernet ONNX export. The exporter folds each batch norm
    into the convolution before it (weight × γ/σ, bias β − μγ/σ): the convolution takes the
    folded weight, and the batch norm becomes the identity plus the folded bias (mean 0,
    variance 1 − ε, γ = 1), which is the same function as long as it stays in eval mode."""
    import onnx
    from onnx import numpy_helper

    graph = onnx.load(str(path)).graph
    weights = {t.name: numpy_helper.to_array(t) for t in graph.initializer}
    convs = [n for n in graph.node if n.op_type == "Conv"]
    if any(n.op_type == "BatchNormalization" for n in graph.node) or len(convs) != 5:
        raise SystemExit(f"{path}: not a flowernet export (5 convolutions, batch norms folded)")
    for k, node in enumerate(convs):
        w = torch.from_numpy(weights[node.input[1]].copy())
        b = torch.from_numpy(weights[node.input[2]].copy())
        if k < 4:
            conv, bn = model.body[k][0], model.body[k][1]
            if conv.weight.shape != w.shape:
                raise SystemExit(f"{path}: layer {k + 1} is {tuple(w.shape)}, flowernet's {tuple(conv.weight.shape)}")
            with torch.no_grad():
                conv.weight.copy_(w)
                bn.weight.fill_(1.0)
                bn.bias.copy_(b)
                bn.running_mean.zero_()
                bn.running_var.fill_(1.0 - bn.eps)
        else:
            with torch.no_grad():
                model.head.weight.copy_(w)
                model.head.bias.copy_(b)
    print(f"started from {path} (batch norms frozen)")


def load(dirname: pathlib.Path):
    scenes = []
    for line in (dirname / "scenes.jsonl").read_text().splitlines():
        meta = json.loads(line)
        name = meta["scene"]
        img = np.asarray(Image.open(dirname / f"{name}.png").convert("RGB"))
        with open(dirname / f"{name}.csv") as f:
            pts = np.array(
                [[float(r["col"]), float(r["row"]), float(r["diameter"])] for r in csv.DictReader(f)],
                dtype=np.float32,
            ).reshape(-1, 3)
        scenes.append((img, pts))
    return scenes


def targets(pts: np.ndarray, h4: int, w4: int):
    heat = np.zeros((h4, w4), np.float32)
    reg = np.zeros((3, h4, w4), np.float32)
    mask = np.zeros((h4, w4), np.float32)
    ys, xs = np.mgrid[0:h4, 0:w4]
    for col, row, dia in pts:
        cx, cy = col / STRIDE, row / STRIDE
        i, j = int(math.floor(cx)), int(math.floor(cy))
        if not (0 <= i < w4 and 0 <= j < h4):
            continue
        sigma = max(0.5, dia / STRIDE / 6.0)
        g = np.exp(-((xs - i) ** 2 + (ys - j) ** 2) / (2 * sigma * sigma))
        np.maximum(heat, g, out=heat)
        heat[j, i] = 1.0
        reg[:, j, i] = (cx - i, cy - j, math.log(max(dia, 1.0)))
        mask[j, i] = 1.0
    return heat, reg, mask


def sample(scenes, size: int, rng: random.Random):
    img, pts = scenes[rng.randrange(len(scenes))]
    h, w = img.shape[:2]
    # A crop on the stride's grid; small scenes are padded with zeros (as the detector pads).
    x0 = STRIDE * rng.randrange(max(1, (w - size) // STRIDE + 1))
    y0 = STRIDE * rng.randrange(max(1, (h - size) // STRIDE + 1))
    crop = np.zeros((size, size, 3), np.uint8)
    part = img[y0 : y0 + size, x0 : x0 + size]
    crop[: part.shape[0], : part.shape[1]] = part
    p = pts.copy()
    p[:, 0] -= x0
    p[:, 1] -= y0
    # The eight symmetries of the square: an orthoimage has no up.
    if rng.random() < 0.5:
        crop = crop[:, ::-1]
        p[:, 0] = size - p[:, 0]
    if rng.random() < 0.5:
        crop = crop[::-1]
        p[:, 1] = size - p[:, 1]
    if rng.random() < 0.5:
        crop = crop.transpose(1, 0, 2)
        p[:, [0, 1]] = p[:, [1, 0]]
    x = crop.astype(np.float32) / 255.0
    # Mild photometric jitter beyond the renderer's: gain and offset per channel.
    x = x * np.float32(rng.uniform(0.85, 1.15)) * np.array([rng.uniform(0.93, 1.07) for _ in range(3)], np.float32)
    x = np.clip(x + np.float32(rng.uniform(-0.05, 0.05)), 0.0, 1.0)
    x = (x - MEAN) / STD
    inside = (p[:, 0] >= 0) & (p[:, 0] < size) & (p[:, 1] >= 0) & (p[:, 1] < size)
    heat, reg, mask = targets(p[inside], size // STRIDE, size // STRIDE)
    return x.transpose(2, 0, 1).copy(), heat, reg, mask


def batch(scenes, n: int, size: int, rng: random.Random):
    xs, hs, rs, ms = zip(*(sample(scenes, size, rng) for _ in range(n)))
    return (
        torch.from_numpy(np.stack(xs)),
        torch.from_numpy(np.stack(hs))[:, None],
        torch.from_numpy(np.stack(rs)),
        torch.from_numpy(np.stack(ms))[:, None],
    )


def loss_fn(model: FlowerNet, x, heat, reg, mask):
    y = model.logits(x)
    p = torch.sigmoid(y[:, 0:1]).clamp(1e-4, 1 - 1e-4)
    pos = heat.eq(1.0).float()
    focal = -(pos * (1 - p) ** 2 * torch.log(p) + (1 - pos) * (1 - heat) ** 4 * p**2 * torch.log(1 - p))
    npos = pos.sum().clamp(min=1.0)
    off = torch.sigmoid(y[:, 1:3])
    l_off = (mask * (off - reg[:, 0:2]).abs()).sum() / npos
    l_size = (mask * (y[:, 3:4] - reg[:, 2:3]).abs()).sum() / npos
    return focal.sum() / npos + l_off + 0.2 * l_size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=pathlib.Path, nargs="+",
                    help="folders written by the detector_dataset example")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("flowernet.onnx"))
    ap.add_argument("--init", type=pathlib.Path, default=None,
                    help="start from these weights: a .pt the script wrote beside its ONNX, or a "
                         "flowernet .onnx (the shipped model, say; its batch norms are folded into "
                         "the convolutions, so they stay frozen while fine-tuning)")
    ap.add_argument("--steps", type=int, default=2500)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--lr", type=float, default=3e-3, help="peak learning rate (one cycle)")
    ap.add_argument("--crop", type=int, default=192)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--yolov8-test-model", type=pathlib.Path, default=None,
                    help="also write the model behind a YOLOv8 output layout, 640 × 640 input")
    a = ap.parse_args()
    torch.manual_seed(a.seed)
    torch.set_num_threads(a.threads)
    rng = random.Random(a.seed)
    scenes = [sc for d in a.data for sc in load(d)]
    held = max(1, len(scenes) // 20)
    train, val = scenes[held:], scenes[:held]
    print(f"{len(train)} training scenes, {len(val)} for validation, "
          f"{sum(len(p) for _, p in scenes)} visible flowers")
    model = FlowerNet()
    frozen_bn = False
    if a.init is not None and a.init.suffix == ".onnx":
        load_onnx(model, a.init)
        frozen_bn = True
    elif a.init is not None:
        model.load_state_dict(torch.load(a.init))
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=a.lr, total_steps=a.steps, pct_start=0.1)
    vrng = random.Random(12345)
    vbatch = [batch(val, a.batch, a.crop, vrng) for _ in range(4)]
    t0 = time.time()
    for step in range(1, a.steps + 1):
        model.train()
        if frozen_bn:
            for m in model.modules():
                if isinstance(m, nn.BatchNorm2d):
                    m.eval()
        x, heat, reg, mask = batch(train, a.batch, a.crop, rng)
        loss = loss_fn(model, x, heat, reg, mask)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 100 == 0 or step == a.steps:
            model.eval()
            with torch.no_grad():
                v = sum(float(loss_fn(model, *b)) for b in vbatch) / len(vbatch)
            print(f"step {step}/{a.steps}: loss {float(loss):.3f}, validation {v:.3f}, "
                  f"{time.time() - t0:.0f} s", flush=True)
    model.eval()
    dummy = torch.zeros(1, 3, 256, 256)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), a.out.with_suffix(".pt"))
    torch.onnx.export(
        model,
        (dummy,),
        str(a.out),
        input_names=["image"],
        output_names=["flowers"],
        dynamic_axes={"image": {2: "height", 3: "width"}, "flowers": {2: "rows", 3: "cols"}},
        opset_version=17,
        dynamo=False,
    )
    if a.yolov8_test_model is not None:
        torch.onnx.export(
            AsYolov8(model).eval(),
            (torch.zeros(1, 3, 640, 640),),
            str(a.yolov8_test_model),
            input_names=["images"],
            output_names=["output0"],
            opset_version=17,
            dynamo=False,
        )
        print(f"wrote {a.yolov8_test_model}")
    n = sum(p.numel() for p in model.parameters())
    print(f"wrote {a.out} ({a.out.stat().st_size} bytes, {n} parameters) after {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
