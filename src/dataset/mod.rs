//! The synthetic visual-audio-tactile dataset: catalogue, renderers, writer.
