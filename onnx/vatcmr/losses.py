"""Losses: cross-entropy on the dominant modality, and the paper's triplet loss."""
from __future__ import annotations

import torch
import torch.nn.functional as F

from .constants import TRIPLET_MARGIN


def triplet_loss(anchor, positive, negative, margin: float = TRIPLET_MARGIN):
    """L = max(||F - P||^2 - ||F - N||^2 + margin, 0), averaged over the batch."""
    dp = (anchor - positive).pow(2).sum(1)
    dn = (anchor - negative).pow(2).sum(1)
    return torch.relu(dp - dn + margin).mean()


def dominant_ce(logits_by_modality: dict, dominant: str, targets):
    """Cross-entropy on the logits of the dominant modality ("joint" = joint head)."""
    if dominant not in logits_by_modality:
        raise ValueError(f"no logits for dominant modality {dominant!r}")
    return F.cross_entropy(logits_by_modality[dominant], targets)
