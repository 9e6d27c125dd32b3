"""The adaptive buffer: per-frame rollout statistics, start sampling and kinematic updates."""
