"""Command-line stages of the VAT-CMR pipeline: train, evaluate, export, baselines, results."""
