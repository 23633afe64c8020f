"""Run folders on disk: atomic writers and run folders (`results`), checkpoints (`checkpoints`, with
the manifest and SHA-256 files of `checkpoint_files`). It imports the config layer only."""
