"""Training the vertex network of the RL-based robust MPC (``robustgait train-rmpc``)."""
