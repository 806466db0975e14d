#!/usr/bin/env python3
"""Times in PyTorch the work `cargo bench --bench classify` times in vern-classify, with the
same thread count, so that the two can be run side by side:

    python3 -m venv /tmp/tv && /tmp/tv/bin/pip install torch torchvision
    /tmp/tv/bin/python tools/pytorch_timing.py [--threads 2] [--repeats 30]

- frame_4x224_small: a 640 x 480 RGB image cut into its 4 quadrants, each resized
  (bilinear) to 224 x 224 and ImageNet-normalised, through MobileNetV3-Small (width 1)
  without its head, a linear embedding to 64 dimensions, L2 normalisation, and the distances
  to 32 cached references; eval mode, no autograd (the bench's frame does the same, its
  preprocessing included);
- train_step_8pairs_112: 16 images of 112 x 112 (8 pairs) in training mode, the contrastive
  loss, backward and an AdamW step.

Prints the median and the quartiles of each, in milliseconds.
"""
import argparse
import statistics
import time

import torch
from torchvision.models import mobilenet_v3_small


class Embedding(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.backbone = mobilenet_v3_small(width_mult=1.0)
        self.proj = torch.nn.Linear(576, 64)

    def forward(self, x):
        f = torch.flatten(self.backbone.avgpool(self.backbone.features(x)), 1)
        return torch.nn.functional.normalize(self.proj(f), dim=1)


def timed(fn, repeats):
    for _ in range(3):
        fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1e3)
    q = statistics.quantiles(ts, n=4)
    return q[1], q[0], q[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=30)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    net = Embedding()
    refs = torch.nn.functional.normalize(torch.randn(32, 64), dim=1)

    net.eval()
    image = torch.randint(0, 256, (480, 640, 3), dtype=torch.uint8)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)

    def tiles_of(img):
        x = img.permute(2, 0, 1).unsqueeze(0).float() / 255.0
        quads = [x[:, :, r:r + 240, c:c + 320] for r in (0, 240) for c in (0, 320)]
        t = torch.nn.functional.interpolate(
            torch.cat(quads), size=(224, 224), mode="bilinear", align_corners=False)
        return (t - mean) / std

    def frame():
        with torch.no_grad():
            e = net(tiles_of(image))
            d = torch.cdist(e, refs) / 2
            return d.view(4, 4, 8).min(dim=2).values.argmin(dim=1)

    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=1e-4)
    batch = torch.randn(16, 3, 112, 112)
    y = torch.tensor([1.0, 0.0] * 4)

    def step():
        opt.zero_grad()
        e = net(batch)
        d = torch.sqrt(((e[:8] - e[8:]) ** 2).sum(1) + 1e-12)
        loss = (y * d ** 2 + (1 - y) * torch.clamp(1.0 - d, min=0) ** 2).mean()
        loss.backward()
        opt.step()

    net.eval()
    m, lo, hi = timed(frame, a.repeats)
    print(f"pytorch {torch.__version__} threads={a.threads}")
    print(f"frame_4x224_small      median {m:8.2f} ms  [{lo:.2f}, {hi:.2f}]")
    net.train()
    m, lo, hi = timed(step, a.repeats)
    print(f"train_step_8pairs_112  median {m:8.2f} ms  [{lo:.2f}, {hi:.2f}]")


if __name__ == "__main__":
    main()
