"""The pure trainer that composes the task, a replay buffer, a demonstrating Policy and SAC (layer 3).

`trainer` (TrainerState, make_trainer, run_chunk: vmappable over members), `replay_buffer` (the
functional ring buffer). The SAC itself (networks, losses, update, its actor as a Policy) is
`auvjax.sac`; the demonstrator is any `auvjax.policies.base.Policy` the caller passes in.
"""
