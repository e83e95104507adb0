"""The engine: the chain's stages (``chain``), the methods and ablations as chains (``ablations``),
goals, a room's geometry and its paths, the gait, the seat height, the single-stage baseline."""
