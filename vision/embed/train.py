"""Train the droplet appearance embedder on synthetic crops (batch-hard triplet loss).

    python -m vision.train_embedder [--steps 1500] [--out vision/models/droplet_embedder.pt]

Each batch holds ``--ids`` synthetic droplet identities with two views each
(vision.embed.crops); the loss is the batch-hard triplet loss (Hermans et
al. 2017) with margin 0.3 on cosine distance. Held-out triplet accuracy
(same-droplet pair closer than a different-droplet pair) is printed at the
end and written to the model card next to the weights.
"""

from __future__ import annotations

import json
import pathlib
import time

import numpy as np
import torch
from tqdm import tqdm

from lbtrack.cli_parser import CommandParser, check_folder, one_line_errors, positive_float, positive_int

from .crops import triplet_batch
from .embedder import DEFAULT_WEIGHTS, EmbedderNet


def batch_hard_loss(f, labels, margin=0.3):
    d = 1 - f @ f.T  # cosine distance
    same = labels[:, None] == labels[None, :]
    eye = torch.eye(len(labels), dtype=torch.bool)
    hardest_pos = torch.where(same & ~eye, d, torch.full_like(d, -1)).max(dim=1).values
    hardest_neg = torch.where(~same, d, torch.full_like(d, 9)).min(dim=1).values
    return torch.relu(hardest_pos - hardest_neg + margin).mean()


def _heldout_features(net, seed, n_ids):
    """Features of two views each of n_ids held-out synthetic identities: (views 1, views 2)."""
    crops, _ = triplet_batch(np.random.default_rng(seed), n_ids, views=2)
    net.eval()
    with torch.inference_mode():
        f = net(torch.from_numpy(crops)[:, None]).numpy()
    return f[0::2], f[1::2]


def triplet_accuracy(net, seed=12345, n_ids=400):
    """Fraction of (anchor, positive, negative) triplets with d(a, p) < d(a, n), held-out identities."""
    a, p = _heldout_features(net, seed, n_ids)
    neg = np.roll(p, 1, axis=0)  # another identity's view
    d_ap = 1 - np.sum(a * p, axis=1)
    d_an = 1 - np.sum(a * neg, axis=1)
    return float(np.mean(d_ap < d_an))


def rank1_retrieval(net, seed=12345, n_ids=400):
    """Harder: fraction of anchors whose own second view is the nearest of all n_ids candidates."""
    a, p = _heldout_features(net, seed, n_ids)
    return float(np.mean(np.argmax(a @ p.T, axis=1) == np.arange(n_ids)))


@one_line_errors
def main(argv=None):
    ap = CommandParser(prog="python -m vision.train_embedder", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=positive_int, default=1500)
    ap.add_argument("--ids", type=positive_int, default=32, help="identities per batch (2 views each)")
    ap.add_argument("--lr", type=positive_float, default=3e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(DEFAULT_WEIGHTS))
    args = ap.parse_args(argv)
    check_folder(pathlib.Path(args.out).parent, "the folder of --out")
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    net = EmbedderNet()
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=args.steps)
    t0 = time.perf_counter()
    bar = tqdm(range(args.steps), desc="embedder", mininterval=1.0)
    for _ in bar:
        crops, labels = triplet_batch(rng, args.ids)
        net.train()
        loss = batch_hard_loss(net(torch.from_numpy(crops)[:, None]), torch.from_numpy(labels))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        bar.set_postfix(loss=f"{loss.item():.3f}")
    wall = time.perf_counter() - t0
    acc = triplet_accuracy(net)
    rank1 = rank1_retrieval(net)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({k: v.half() if v.is_floating_point() else v for k, v in net.state_dict().items()}, out)
    card = {
        "model": "EmbedderNet (4 strided conv + BN + ReLU, GAP, linear 64->128, L2)",
        "input": "32x32 grey crop, box enlarged x1.3",
        "data": "vision.embed.crops synthetic identities",
        "loss": "batch-hard triplet, margin 0.3, cosine",
        "steps": args.steps,
        "ids_per_batch": args.ids,
        "seed": args.seed,
        "wall_s": round(wall, 1),
        "heldout_triplet_accuracy": acc,
        "heldout_rank1_retrieval_of_400": rank1,
        "machine": "2-core x86_64 CPU (the development machine)",
    }
    out.with_suffix(".json").write_text(json.dumps(card, indent=1) + "\n")
    print(
        f"triplet accuracy {acc:.4f}, rank-1 retrieval among 400 {rank1:.4f} on held-out synthetic crops; "
        f"{wall:.0f} s; wrote {out}"
    )


if __name__ == "__main__":
    main()
