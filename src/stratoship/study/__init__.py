"""Studies built on the engine: the paper's reproduction and later campaigns."""
