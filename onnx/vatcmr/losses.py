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


def hardest_negatives(anchor, candidates, anchor_labels, candidate_labels):
    """For each anchor, the candidate of another label nearest to it (batch-hard mining,
    Hermans et al. 2017): the triplet loss is unchanged, only the negative is chosen."""
    d = torch.cdist(anchor.detach(), candidates.detach()).pow(2)
    same = anchor_labels[:, None] == candidate_labels[None, :]
    return candidates[d.masked_fill(same, float("inf")).argmin(1)]


def dominant_ce(logits_by_modality: dict, dominant: str, targets):
    """Cross-entropy on the logits of the dominant modality ("joint" = joint head)."""
    if dominant not in logits_by_modality:
        raise ValueError(f"no logits for dominant modality {dominant!r}")
    return F.cross_entropy(logits_by_modality[dominant], targets)
