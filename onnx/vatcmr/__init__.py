"""VAT-CMR: visual-audio-tactile cross-modal retrieval (model, data, losses, metrics)."""
