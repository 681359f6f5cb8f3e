"""The V2F stress model: Stage 1 material estimates, Stage 2 Hertz stress, Stage 3 physics-guided residual network."""
