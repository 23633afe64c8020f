"""The host side (layer 4): what runs outside the jitted programs.

Run folders and atomic writes (`results`), checkpoints, the `train.py` loop (`training`, with
its metric files, run state and compile caches), `evaluate.py` (`evaluation`, `episodes`,
`statistics`), model selection (`selection`), figures (`plots`), TensorBoard, `study.py` and
`sweep.py`, and the command lines (`cli`). It may import every layer below; none imports it.
"""
