"""One generic builder: a Darknet cfg -> a PyTorch module (YOLOv3-tiny and kin).

Supported layers: ``[convolutional]`` (batch norm, leaky 0.1 or linear),
``[maxpool]`` (including Darknet's size-2 stride-1 pool, which pads right and
bottom by repeating the edge: a -inf padding never wins a max, and zero
padding would be wrong because leaky outputs can be negative), ``[route]``,
``[upsample]`` (nearest) and ``[yolo]`` (raw head output; decoding lives in
the detector). BatchNorm uses Darknet's epsilon 1e-5 and rolling statistics
0.99/0.01 (PyTorch momentum 0.01).
"""

from __future__ import annotations

import torch
from torch import nn

from .darknet_cfg import CfgError, get_int, get_ints, parse_cfg


class _MaxPoolDarknet(nn.Module):
    def __init__(self, size, stride):
        super().__init__()
        self.size, self.stride = size, stride

    def forward(self, x):
        if self.stride == 1 and self.size == 2:
            x = nn.functional.pad(x, (0, 1, 0, 1), mode="replicate")
        return nn.functional.max_pool2d(x, self.size, self.stride)


class YoloHead(nn.Module):
    """Marks a [yolo] output and holds what decoding and the loss need from its cfg section.

    Attributes
    ----------
    all_anchors : list of (w, h)
        Every anchor of the cfg (px at the network input size): the loss picks
        each truth's best anchor among all of them.
    mask : list of int
        Indices into ``all_anchors`` of this head's anchors.
    anchors : list of (w, h)
        This head's anchors, ``[all_anchors[k] for k in mask]``.
    classes : int
    """

    def __init__(self, all_anchors, mask, classes):
        super().__init__()
        self.all_anchors = all_anchors
        self.mask = mask
        self.anchors = [all_anchors[k] for k in mask]
        self.classes = classes

    def forward(self, x):
        return x


class DarknetModel(nn.Module):
    """A network built from cfg sections; forward returns the list of [yolo] outputs.

    Attributes
    ----------
    sections : list of dict
        The parsed cfg ([net] first).
    width, height, channels : int
        Network input size from [net].
    """

    def __init__(self, cfg):
        super().__init__()
        self.sections = parse_cfg(cfg) if not isinstance(cfg, list) else cfg
        net = self.sections[0]
        self.width, self.height = get_int(net, "width"), get_int(net, "height")
        self.channels = get_int(net, "channels", 3)
        self.layers = nn.ModuleList()
        self.kinds: list[str] = []
        self.routes: dict[int, list[int]] = {}
        out_channels: list[int] = []
        c = self.channels
        for i, s in enumerate(self.sections[1:]):
            kind = s["type"]
            if kind == "convolutional":
                filters, size = get_int(s, "filters"), get_int(s, "size")
                stride, bn = get_int(s, "stride", 1), get_int(s, "batch_normalize", 0)
                pad = (size - 1) // 2 if get_int(s, "pad", 0) else 0
                act = s.get("activation", "linear")
                if act not in ("leaky", "linear"):
                    raise CfgError(f"layer {i}: activation {act!r} not supported (leaky, linear)")
                mods = [nn.Conv2d(c, filters, size, stride, pad, bias=not bn)]
                if bn:
                    mods.append(nn.BatchNorm2d(filters, eps=1e-5, momentum=0.01))
                if act == "leaky":
                    mods.append(nn.LeakyReLU(0.1))
                layer = nn.Sequential(*mods)
                c = filters
            elif kind == "maxpool":
                layer = _MaxPoolDarknet(get_int(s, "size"), get_int(s, "stride", 1))
            elif kind == "upsample":
                layer = nn.Upsample(scale_factor=get_int(s, "stride", 2), mode="nearest")
            elif kind == "route":
                idx = [j if j >= 0 else i + j for j in get_ints(s, "layers")]
                if any(j < 0 or j >= i for j in idx):
                    raise CfgError(f"layer {i}: route to a layer that does not precede it")
                self.routes[i] = idx
                c = sum(out_channels[j] for j in idx)
                layer = nn.Identity()
            elif kind == "yolo":
                anchors = get_ints(s, "anchors")
                mask = get_ints(s, "mask")
                pairs = [(anchors[2 * k], anchors[2 * k + 1]) for k in range(len(anchors) // 2)]
                if any(k < 0 or k >= len(pairs) for k in mask):
                    raise CfgError(f"layer {i}: [yolo] mask {mask} names anchors that the cfg does not list")
                layer = YoloHead(pairs, mask, get_int(s, "classes"))
                if c != len(mask) * (5 + layer.classes):
                    raise CfgError(f"layer {i}: [yolo] needs filters = {len(mask)}*(5+classes) before it")
            else:
                raise CfgError(f"layer {i}: [{kind}] is not supported")
            self.layers.append(layer)
            self.kinds.append(kind)
            out_channels.append(c)

    def forward(self, x):
        outputs, heads = [], []
        for i, (kind, layer) in enumerate(zip(self.kinds, self.layers)):
            if kind == "route":
                x = torch.cat([outputs[j] for j in self.routes[i]], dim=1)
            else:
                x = layer(x)
            if kind == "yolo":
                heads.append(x)
            outputs.append(x)
        return heads

    @property
    def yolo_heads(self) -> list[YoloHead]:
        """The [yolo] heads in output order."""
        return [layer for layer in self.layers if isinstance(layer, YoloHead)]

    def conv_layers(self):
        """(conv, batchnorm or None) of every [convolutional], in cfg order (the .weights order)."""
        out = []
        for kind, layer in zip(self.kinds, self.layers):
            if kind == "convolutional":
                bn = layer[1] if len(layer) > 1 and isinstance(layer[1], nn.BatchNorm2d) else None
                out.append((layer[0], bn))
        return out


def count_parameters(model: nn.Module) -> int:
    """Trainable parameters (BN running statistics excluded)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
