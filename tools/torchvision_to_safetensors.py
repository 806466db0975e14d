#!/usr/bin/env python3
"""Converts torchvision's ImageNet-pretrained MobileNetV3 to the safetensors file that
`train --backbone FILE` starts from.

Run where torchvision can download its weights (they are not part of VERN-rs):

    python3 -m venv /tmp/tv && /tmp/tv/bin/pip install torch torchvision safetensors
    /tmp/tv/bin/python tools/torchvision_to_safetensors.py small out/mobilenet_v3_small.safetensors
    /tmp/tv/bin/python tools/torchvision_to_safetensors.py large out/mobilenet_v3_large.safetensors

torchvision publishes ImageNet weights for MobileNetV3-Small and -Large at width 1.0
(`--weights` picks among them; the default is each model's DEFAULT). The file keeps
torchvision's state_dict names (`features.N.block.M...`, batch-norm statistics and
`num_batches_tracked` included); vern-classify loads every `features.*` tensor and leaves
the ImageNet head (`classifier.*`) unused. Train with the matching architecture and width:

    cargo run --release -p vern-eval --example train -- --data photos --arch small --width 1.0 \
        --size 224 --backbone out/mobilenet_v3_small.safetensors --out out/my-classifier

A local torchvision checkpoint (`.pth`, a state_dict) converts with `--from FILE`.
"""
import argparse
import sys

import torch
from safetensors.torch import save_file
from torchvision import models


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("arch", choices=["small", "large"], help="MobileNetV3 architecture")
    p.add_argument("out", help="the safetensors file to write")
    p.add_argument("--weights", default="DEFAULT",
                   help="torchvision's weights enum member, e.g. IMAGENET1K_V1 (default DEFAULT)")
    p.add_argument("--from", dest="src", help="convert this local state_dict (.pth) instead")
    a = p.parse_args()
    build = models.mobilenet_v3_small if a.arch == "small" else models.mobilenet_v3_large
    if a.src:
        model = build(weights=None)
        model.load_state_dict(torch.load(a.src, map_location="cpu", weights_only=True))
    else:
        enum = models.MobileNet_V3_Small_Weights if a.arch == "small" else models.MobileNet_V3_Large_Weights
        model = build(weights=getattr(enum, a.weights))
    state = {k: v.detach().contiguous().to(torch.float32) if v.is_floating_point() else v.contiguous()
             for k, v in model.state_dict().items()}
    save_file(state, a.out, metadata={"source": f"torchvision mobilenet_v3_{a.arch} {a.src or a.weights}"})
    n = sum(v.numel() for k, v in state.items() if k.startswith("features."))
    print(f"wrote {a.out}: {len(state)} tensors, {n} backbone values", file=sys.stderr)


if __name__ == "__main__":
    main()
