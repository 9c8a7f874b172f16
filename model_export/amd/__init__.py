"""AMD Studio: autoregressive motion diffusion on real mocap (Python reference of the contract)."""
