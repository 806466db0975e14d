#!/usr/bin/env python3
"""Writes the parity fixtures of vern-classify from torchvision's MobileNetV3.

Run by a developer, not by CI:

    python3 -m venv /tmp/tv && /tmp/tv/bin/pip install torch torchvision safetensors
    /tmp/tv/bin/python tools/torchvision_fixture.py vern-classify/tests/fixtures

For MobileNetV3-Small at width 0.5 (with a 10-class head) and MobileNetV3-Large at width
0.35 it writes seeded random weights with non-trivial batch-norm statistics
(`<name>.safetensors`, torchvision's state_dict names), and an input with the outputs
torchvision computes from it (`<name>_io.safetensors`):

- `input`: [2, 3, 64, 64]; `eval_features` (pooled backbone output), `eval_logits`;
- `train_features`: the pooled features in training mode (batch statistics), and the
  running statistics of two batch norms after that one training-mode forward
  (`train_running_mean.<bn>`, `train_running_var.<bn>`);
- for the small network, the siamese embedding of vern-classify (backbone, pooling, a
  linear `embedding` to 16 dimensions, L2 normalisation) on a batch of 4 images in training
  mode: pairs (0, 2) and (1, 3) with labels [1, 0], the contrastive loss with margin 1
  (`loss`), and the gradients of a few tensors (`grad.<name>`).
"""
import sys
from pathlib import Path

import torch
from safetensors.torch import save_file
from torchvision.models import mobilenet_v3_large, mobilenet_v3_small


def randomise_bn(model, gen):
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            c = m.num_features
            with torch.no_grad():
                m.weight.copy_(0.5 + torch.rand(c, generator=gen))
                m.bias.copy_(0.1 * torch.randn(c, generator=gen))
                m.running_mean.copy_(0.1 * torch.randn(c, generator=gen))
                m.running_var.copy_(0.5 + torch.rand(c, generator=gen))


def pooled(model, x):
    return torch.flatten(model.avgpool(model.features(x)), 1)


def bn_names(model):
    return [n for n, m in model.named_modules() if isinstance(m, torch.nn.BatchNorm2d)]


def write(out, name, model, extra_weights=None, siamese=False):
    gen = torch.Generator().manual_seed(1234)
    randomise_bn(model, gen)
    model.eval()
    x = torch.randn(2, 3, 64, 64, generator=gen)
    io = {"input": x}
    with torch.no_grad():
        io["eval_features"] = pooled(model, x)
        io["eval_logits"] = model(x)
    # One training-mode forward of the backbone: batch statistics, running stats updated.
    state = {k: v.clone() for k, v in model.state_dict().items()}
    model.train()
    with torch.no_grad():
        io["train_features"] = pooled(model, x)
    bns = bn_names(model)
    for bn in (bns[0], bns[-1]):
        mod = dict(model.named_modules())[bn]
        io[f"train_running_mean.{bn}"] = mod.running_mean.clone()
        io[f"train_running_var.{bn}"] = mod.running_var.clone()
    model.load_state_dict(state)
    weights = {k: v.contiguous() for k, v in state.items()}
    if siamese:
        dim = 16
        emb = torch.nn.Linear(model.classifier[0].in_features, dim)
        with torch.no_grad():
            emb.weight.copy_(torch.randn(dim, emb.in_features, generator=gen) / emb.in_features ** 0.5)
            emb.bias.copy_(0.1 * torch.randn(dim, generator=gen))
        weights["embedding.weight"] = emb.weight.detach().clone()
        weights["embedding.bias"] = emb.bias.detach().clone()
        model.train()
        xs = torch.randn(4, 3, 64, 64, generator=gen)
        e = torch.nn.functional.normalize(emb(pooled(model, xs)), dim=1, eps=1e-12)
        a, b = e[:2], e[2:]
        y = torch.tensor([1.0, 0.0])
        d = torch.sqrt(((a - b) ** 2).sum(1) + 1e-12)
        loss = (y * d ** 2 + (1 - y) * torch.clamp(1.0 - d, min=0) ** 2).mean()
        loss.backward()
        io["siamese_input"] = xs
        io["loss"] = loss.detach().reshape(1)
        params = dict(model.named_parameters())
        for n in ["features.0.0.weight", "features.1.block.0.0.weight",
                  "features.4.block.2.fc1.weight", f"features.{len(model.features) - 1}.1.weight"]:
            io[f"grad.{n}"] = params[n].grad.clone()
        io["grad.embedding.weight"] = emb.weight.grad.clone()
        model.load_state_dict(state)
    save_file(weights, str(out / f"{name}.safetensors"))
    save_file({k: v.contiguous() for k, v in io.items()}, str(out / f"{name}_io.safetensors"))


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "vern-classify/tests/fixtures")
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(0)
    write(out, "small_w050", mobilenet_v3_small(width_mult=0.5, num_classes=10), siamese=True)
    torch.manual_seed(1)
    write(out, "large_w035", mobilenet_v3_large(width_mult=0.35, num_classes=10))
    for f in sorted(out.glob("*.safetensors")):
        print(f"{f}: {f.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
