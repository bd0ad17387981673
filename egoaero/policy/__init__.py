"""Policy learning on the EgoAeroTrack-v1 task: stage I hand-trajectory tracking (bounded corrections around the
retargeted reference) trained with PPO, and the policies the evaluate stage rolls out."""
