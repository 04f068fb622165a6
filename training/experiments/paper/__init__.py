"""The paper's tables and figures, measured here beside the published numbers."""
