"""Load an aurl checkpoint into the AuRL reference architecture, in PyTorch.

    python3 scripts/load_checkpoint.py RUN/checkpoints/step-N/model.safetensors [--width W]

aurl's pretraining checkpoints (`aurl pretrain`) store their tensors under the names the authors'
PyTorch model gives them (`online_encoder.net.layer2.0.downsample.0.weight`,
`online_predictor.3.bias`, `target_encoder.projector.1.running_var`, ...), linear weights as
(out, in). This script builds that model (`Byol` below, with the encoder "resnetish-18" as the
paper describes it; a SimSiam checkpoint, `--method simsiam`, has no target network and
gets none), loads the file with `load_state_dict`, and prints the latent of a zero
input as a check. `num_batches_tracked`, which aurl does not count, is the only key allowed
to be missing. The width multiplier and microphones are read from the file's shapes unless
given. Needs torch and safetensors.

Use it from Python as

    from load_checkpoint import load
    model = load("model.safetensors")       # a Byol module, in eval mode
    latent = model.online_encoder.net(x)    # x: (batch, microphones, 16, frames)
"""
import argparse
import json

import torch
from safetensors.torch import load_file
from torch import nn

STAGES = (64, 128, 256, 512)
POOLED = (4, 6)
LATENT = 512
HIDDEN = 4096
PROJECTION = 256


class BasicBlock(nn.Module):
    def __init__(self, cin, cout, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)
            )

    def forward(self, x):
        shortcut = x if self.downsample is None else self.downsample(x)
        y = torch.relu(self.bn1(self.conv1(x)))
        return torch.relu(self.bn2(self.conv2(y)) + shortcut)


class ResNetish18(nn.Module):
    """BasicBlocks [2, 2, 2, 2]; a stride-1 7x7 stem; pooled to (4, 6); a linear to 512."""

    def __init__(self, mics, width=1.0):
        super().__init__()
        c = [max(1, round(s * width)) for s in STAGES]
        self.conv1 = nn.Conv2d(mics, c[0], 7, 1, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(c[0])
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        cin = c[0]
        for k, (cout, stride) in enumerate(zip(c, (1, 2, 2, 2))):
            layer = nn.Sequential(BasicBlock(cin, cout, stride), BasicBlock(cout, cout, 1))
            setattr(self, f"layer{k + 1}", layer)
            cin = cout
        self.avgpool = nn.AdaptiveAvgPool2d(POOLED)
        self.fc = nn.Linear(c[3] * POOLED[0] * POOLED[1], LATENT)

    def pooled(self, x):
        x = self.maxpool(torch.relu(self.bn1(self.conv1(x))))
        for k in range(4):
            x = getattr(self, f"layer{k + 1}")(x)
        return torch.flatten(self.avgpool(x), 1)

    def forward(self, x):
        return self.fc(self.pooled(x))


def mlp(cin, hidden, cout):
    return nn.Sequential(nn.Linear(cin, hidden), nn.BatchNorm1d(hidden), nn.ReLU(), nn.Linear(hidden, cout))


class Encoder(nn.Module):
    """The encoder and BYOL's projector, which reads the pooled features (the reference
    code's choice, aurl's default) or the latent."""

    def __init__(self, mics, width, pooled=True):
        super().__init__()
        self.net = ResNetish18(mics, width)
        self.pooled = pooled
        hidden = max(1, round(HIDDEN * width))
        cin = self.net.fc.in_features if pooled else LATENT
        self.projector = mlp(cin, hidden, PROJECTION)

    def forward(self, x):
        r = self.net.pooled(x) if self.pooled else self.net(x)
        return self.projector(r)


class Byol(nn.Module):
    def __init__(self, mics, width=1.0, pooled=True, target=True):
        super().__init__()
        self.online_encoder = Encoder(mics, width, pooled)
        hidden = max(1, round(HIDDEN * width))
        self.online_predictor = mlp(PROJECTION, hidden, PROJECTION)
        self.target_encoder = Encoder(mics, width, pooled) if target else None

    def forward(self, x):
        prediction = self.online_predictor(self.online_encoder(x))
        if self.target_encoder is None:
            return prediction, None
        return prediction, self.target_encoder(x)


def shape_of(tensors):
    """Microphones, width and where the projector reads, from the tensors' shapes."""
    stem = tensors["online_encoder.net.conv1.weight"].shape
    width = stem[0] / STAGES[0]
    projector_in = tensors["online_encoder.projector.0.weight"].shape[1]
    return stem[1], width, projector_in != LATENT


def load(path, width=None):
    tensors = load_file(path)
    mics, found_width, pooled = shape_of(tensors)
    target = any(k.startswith("target_encoder.") for k in tensors)
    model = Byol(mics, width or found_width, pooled, target)
    missing, unexpected = model.load_state_dict(tensors, strict=False)
    missing = [k for k in missing if not k.endswith("num_batches_tracked")]
    if missing or unexpected:
        raise SystemExit(f"{path}: missing {missing}, unexpected {unexpected}")
    return model.eval()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--width", type=float)
    parser.add_argument("--frames", type=int, default=113)
    args = parser.parse_args()
    model = load(args.checkpoint, args.width)
    mics = model.online_encoder.net.conv1.in_channels
    with torch.no_grad():
        latent = model.online_encoder.net(torch.zeros(1, mics, 16, args.frames))
    params = sum(p.numel() for p in model.online_encoder.net.parameters())
    print(json.dumps({
        "checkpoint": args.checkpoint,
        "microphones": mics,
        "encoder_parameters": params,
        "latent_of_zeros_first": [round(v, 6) for v in latent[0, :4].tolist()],
    }))


if __name__ == "__main__":
    main()
