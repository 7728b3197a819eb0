"""TS-LA tools: disturbance, recording, replay, training, experiments and the ``tsla`` CLI."""
